//! The work of each process on its input messages, without any transport: a stage reads wire
//! messages and fills the body of its output message in place; the process around it sets the
//! header and publishes. Each stage is deterministic given its inputs (randomness comes from
//! the header's episode seed through [`stage_seed`]).

use math::pose_to_array;
use msgs::{GraspSet, Header, PoseBatch, RgbdFrame, SceneTask, TaskPrompt};
use planner::{Kind, RankInput, Ranker, Sight, grasps_for};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use world::{Catalogue, Face, Level, Shelf};

use crate::PipelineError;
use crate::convert::{camera_of, class_of, pose_of, shelf_of, text_lossy};

/// Which stage draws from an episode seed (each its own stream).
#[derive(Clone, Copy, Debug)]
pub enum Stream {
    Grasp = 1,
    Sampler = 2,
    /// The robot: its motion planning and its second looks.
    Executor = 3,
}

/// The seed of `stream` for episode seed `seed` (splitmix64 of both, so streams never overlap).
pub fn stage_seed(seed: u64, stream: Stream) -> u64 {
    let mut z = seed ^ (stream as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Perception: frame + prompt -> scene task (target, confidence, level, face, placement, the
/// target's estimated pile pose, heightmap, mask, Phi).
pub struct Perception {
    pub sight: Sight,
    pub catalogue: Catalogue,
}

impl Perception {
    pub fn run(
        &mut self,
        frame: &RgbdFrame,
        prompt: &TaskPrompt,
        out: &mut SceneTask,
    ) -> Result<(), PipelineError> {
        let camera = camera_of(frame)?;
        let shelf = Shelf::with_objects(&self.catalogue, &shelf_of(prompt)?);
        let sentence = prompt.prompt.as_str("task_prompt.prompt")?;
        let seen = self.sight.see(&frame.rgb, &frame.depth, &camera, sentence, &shelf, &self.catalogue)?;
        let p = &seen.perceived;
        out.confidence = p.confidence;
        out.level = Level::ALL.iter().position(|l| *l == p.level).unwrap_or(0) as u32;
        out.face = Face::ALL.iter().position(|f| *f == p.face).unwrap_or(0) as u32;
        out.heightmap.copy_from_slice(&p.heightmap);
        for (o, &m) in out.mask.iter_mut().zip(&p.mask) {
            *o = u8::from(m);
        }
        out.phi.copy_from_slice(&p.phi);
        if let Some(placement) = p.placement {
            out.has_placement = 1;
            out.placement = pose_to_array(&placement);
        }
        match (p.target, &seen.estimate, &seen.reason) {
            (Some(class), Some(estimate), None) => {
                out.target_class = class.index() as i32;
                out.object_pose = pose_to_array(&estimate.pose);
            }
            (_, _, reason) => {
                out.target_class = -1;
                out.reason = text_lossy(reason.as_deref().unwrap_or("no target"));
            }
        }
        Ok(())
    }
}

/// Grasps: pick grasps on the frame's depth under the predicted mask (object frame of the
/// estimated pose) and place grasps at the placement. No target, or no grasps: an empty set.
pub fn grasp_set(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    task: &SceneTask,
    seed: u64,
    out: &mut GraspSet,
) -> Result<Option<String>, PipelineError> {
    if task.target_class < 0 || task.has_placement == 0 {
        return Ok(Some("no target".into()));
    }
    let class = class_of(task.target_class, "scene_task.target_class")?;
    let camera = camera_of(frame)?;
    let mask: Vec<bool> = task.mask.iter().map(|&m| m != 0).collect();
    let object = pose_of(&task.object_pose, "scene_task.object_pose")?;
    let placement = pose_of(&task.placement, "scene_task.placement")?;
    let mut rng = ChaCha8Rng::seed_from_u64(stage_seed(seed, Stream::Grasp));
    let (picks, places) =
        match grasps_for(&frame.depth, &camera, &mask, catalogue.model(class), &object, &placement, &mut rng)
        {
            Ok(g) => g,
            Err(reason) => return Ok(Some(reason)),
        };
    // Grasps come best first; more than fit are not worth sending.
    let picks: Vec<[f32; 6]> = picks.iter().take(msgs::MAX_GRASPS).map(|g| g.to_array()).collect();
    let places: Vec<[f32; 6]> = places.iter().take(msgs::MAX_GRASPS).map(|g| g.to_array()).collect();
    out.pick_count = msgs::fill("grasp_set.pick", &mut out.pick, &picks)?;
    out.place_count = msgs::fill("grasp_set.place", &mut out.place, &places)?;
    Ok(None)
}

fn grasps_of(a: &[[f32; 6]]) -> Vec<grasp::Grasp> {
    a.iter().map(|g| grasp::Grasp::from_array(*g)).collect()
}

/// The sampler: scene task + grasps -> ranked reorientation poses with their M1, M2 scores.
pub struct Sampler {
    pub ranker: Ranker,
    pub catalogue: Catalogue,
}

impl Sampler {
    pub fn kind(&self) -> Kind {
        self.ranker.kind
    }

    /// Fills `out`; returns why it is empty, if it is.
    pub fn run(
        &mut self,
        task: &SceneTask,
        grasps: &GraspSet,
        seed: u64,
        out: &mut PoseBatch,
    ) -> Result<Option<String>, PipelineError> {
        if task.target_class < 0 {
            return Ok(Some("no target".into()));
        }
        if grasps.picks().is_empty() || grasps.places().is_empty() {
            return Ok(Some("no grasps".into()));
        }
        let class = class_of(task.target_class, "scene_task.target_class")?;
        let object = pose_of(&task.object_pose, "scene_task.object_pose")?;
        let (picks, places) = (grasps_of(grasps.picks()), grasps_of(grasps.places()));
        let (in1, in2) =
            self.ranker.features(&task.heightmap, class, &object).map_err(PipelineError::Stage)?;
        // The grid ranking and the sampler have no footprint filter; ReorientBot, which has,
        // runs in one process (its poses are paired with grasps a pose batch cannot carry).
        let input = RankInput {
            class,
            phi: &task.phi,
            picks: &picks,
            places: &places,
            in1: &in1,
            in2: &in2,
            clear_of: &[],
        };
        let ranked = self
            .ranker
            .rank(&input, &self.catalogue, stage_seed(seed, Stream::Sampler))
            .map_err(PipelineError::Stage)?;
        let n = ranked.poses.len().min(msgs::MAX_POSES);
        let poses: Vec<[f32; 7]> = ranked.poses[..n].iter().map(pose_to_array).collect();
        out.count = msgs::fill("pose_batch.poses", &mut out.poses, &poses)?;
        msgs::fill("pose_batch.m1", &mut out.m1, &ranked.m1[..n])?;
        msgs::fill("pose_batch.m2", &mut out.m2, &ranked.m2[..n])?;
        Ok((n == 0).then(|| "every sample left the table".to_string()))
    }
}

/// Perception's reason for "no target", if the scene task has none.
pub fn no_target_reason(task: &SceneTask) -> Option<String> {
    (task.target_class < 0).then(|| task.reason.as_str("scene_task.reason").unwrap_or("?").to_string())
}

/// What the executor keeps of the upstream messages of one episode.
#[derive(Clone, Debug)]
pub struct Upstream {
    pub scene_task: Header,
    pub grasp_set: Header,
    pub pose_batch: PoseBatch,
    /// Perception's reason for "no target", if any.
    pub reason: Option<String>,
}
