//! `reorientdiff`, `reorientdiff-noguide` and `reorientbot` as `episode::Planner`s.

use std::path::Path;
use std::time::Instant;

use episode::candidates::{resting_pose, table_grid};
use episode::{PlanContext, Planner, StageTimes};
use grasp::{Grasp, GraspParams, pick_grasps, place_grasps};
use math::{Pose, pose_to_array, quat_from_xyzw};
use models::sampler::{Noise, Request, SamplerConfig, SamplerModels, Samples, sample};
use models::{Feasibility, FeasibilityInput, Manifest, SceneTask, ScoreModel, TextEncoder};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use world::{ObjectModel, Shelf};

use crate::{Perceived, Perceiver, PlannerError};

/// Which learned planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Guided diffusion sampling (`guided`) or the sampler without feasibility guidance.
    ReorientDiff { guided: bool },
    /// Rejection sampling over the candidate grid, ranked by M1 * M2.
    ReorientBot,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::ReorientDiff { guided: true } => "reorientdiff",
            Kind::ReorientDiff { guided: false } => "reorientdiff-noguide",
            Kind::ReorientBot => "reorientbot",
        }
    }

    /// The planner called `name`, if it is a learned one.
    pub fn by_name(name: &str) -> Option<Kind> {
        [Kind::ReorientDiff { guided: true }, Kind::ReorientDiff { guided: false }, Kind::ReorientBot]
            .into_iter()
            .find(|k| k.name() == name)
    }
}

/// Motion planning tries at most this many of ReorientBot's best-ranked grid candidates.
pub const REORIENTBOT_BUDGET: usize = 20;

/// What the last proposal saw and produced (for reports and pictures).
#[derive(Debug, Clone)]
pub struct Proposal {
    pub perceived: Perceived,
    pub estimate: pose::PoseEstimate,
    pub picks: Vec<Grasp>,
    pub places: Vec<Grasp>,
    /// Every sample (ReorientDiff) with its scores; None for ReorientBot.
    pub samples: Option<Samples>,
    /// The proposed poses, in order.
    pub poses: Vec<Pose>,
}

/// One task's perception, pose estimate, grasps and feasibility inputs.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub perceived: Perceived,
    pub estimate: pose::PoseEstimate,
    pub picks: Vec<Grasp>,
    pub places: Vec<Grasp>,
    pub in1: FeasibilityInput,
    pub in2: FeasibilityInput,
}

/// A learned planner with its models.
pub struct LearnedPlanner {
    pub kind: Kind,
    perceiver: Perceiver,
    m1: Feasibility,
    m2: Feasibility,
    diffusion: ScoreModel,
    pub sampler: SamplerConfig,
    estimator: pose::Estimator,
    stages: Option<StageTimes>,
    note: Option<String>,
    pub last: Option<Proposal>,
}

/// A sampled pose made physical: its rotation and xy, resting on the table.
fn on_table(model: &ObjectModel, q: &[f32; 7]) -> Option<Pose> {
    let rotation = quat_from_xyzw([q[3], q[4], q[5], q[6]])?;
    Some(resting_pose(model, [q[0], q[1]], rotation))
}

impl LearnedPlanner {
    /// Opens the models of `dir` (its `manifest.toml`) with `threads` intra-op threads each.
    pub fn open(kind: Kind, dir: &Path, threads: usize) -> Result<Self, PlannerError> {
        let manifest = Manifest::load(dir)?;
        let perceiver =
            Perceiver::new(TextEncoder::open(&manifest, threads)?, SceneTask::open(&manifest, threads)?);
        let diffusion = ScoreModel::open(&manifest, threads)?;
        let sampler = SamplerConfig {
            guidance: matches!(kind, Kind::ReorientDiff { guided: true }),
            ..diffusion.defaults.clone()
        };
        Ok(LearnedPlanner {
            kind,
            perceiver,
            m1: Feasibility::open(&manifest, "m1", threads)?,
            m2: Feasibility::open(&manifest, "m2", threads)?,
            diffusion,
            sampler,
            estimator: pose::Estimator::new(),
            stages: None,
            note: None,
            last: None,
        })
    }

    /// Perception alone on a frame (the `perceive` command).
    pub fn perceiver(&mut self) -> &mut Perceiver {
        &mut self.perceiver
    }

    fn try_propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Result<Vec<Pose>, String> {
        let mut stages = StageTimes::default();
        let prepared = self.prepare(ctx, rng, &mut stages);
        let result = prepared.and_then(|prep| {
            let t = Instant::now();
            let ranked = self.rank(&prep, ctx.catalogue, rng);
            stages.sampling_ms = t.elapsed().as_secs_f64() * 1e3;
            let (poses, samples) = ranked?;
            self.last = Some(Proposal {
                perceived: prep.perceived,
                estimate: prep.estimate,
                picks: prep.picks,
                places: prep.places,
                samples,
                poses: poses.clone(),
            });
            Ok(poses)
        });
        self.stages = Some(stages);
        result
    }

    /// Perception, the pose estimate, grasps and the feasibility features of one task.
    pub fn prepare(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut ChaCha8Rng,
        stages: &mut StageTimes,
    ) -> Result<Prepared, String> {
        let t0 = Instant::now();
        self.last = None;
        let frame = ctx.scene.camera_frame(ctx.catalogue);
        let shelf = Shelf::with_objects(ctx.catalogue, &ctx.scene.shelf_objects);
        let p = self
            .perceiver
            .perceive(&frame.rgb, &frame.depth, &frame.camera, &ctx.task.prompt, &shelf, ctx.catalogue)
            .map_err(|e| format!("perception: {e}"))?;
        let Some(class) = p.target else {
            return Err(format!("no target: {}", p.reason.clone().unwrap_or_default()));
        };
        if class != ctx.task.target_class {
            return Err(format!(
                "perception chose {} but the task's target is {}",
                class.ycb_id(),
                ctx.task.target_class.ycb_id()
            ));
        }
        let placement = p.placement.ok_or("no placement on the shelf map")?;
        let model = ctx.catalogue.model(class);
        let estimate = self
            .estimator
            .estimate(model, &frame.rgb, &frame.depth, &p.mask, &frame.camera)
            .map_err(|e| format!("pose estimate: {e}"))?;
        stages.perception_ms = t0.elapsed().as_secs_f64() * 1e3;

        let t1 = Instant::now();
        let to_object = estimate.pose.inverse();
        let picks: Vec<Grasp> =
            pick_grasps(&frame.depth, &frame.camera, &p.mask, &GraspParams::default(), rng)
                .map_err(|e| format!("pick grasps: {e}"))?
                .iter()
                .map(|g| g.transformed(&to_object))
                .collect();
        let places = place_grasps(model, &placement, &GraspParams::default(), rng)
            .map_err(|e| format!("place grasps: {e}"))?;
        stages.grasps_ms = t1.elapsed().as_secs_f64() * 1e3;
        if picks.is_empty() || places.is_empty() {
            return Err("no grasps".into());
        }
        let err = |e: models::ModelError| e.to_string();
        let object_pose = pose_to_array(&estimate.pose);
        let class_index = class.index();
        let in1 = FeasibilityInput {
            feature: self.m1.encode(&p.heightmap).map_err(err)?,
            class_index,
            object_pose,
        };
        let in2 = FeasibilityInput {
            feature: self.m2.encode(&p.heightmap).map_err(err)?,
            class_index,
            object_pose,
        };
        Ok(Prepared { perceived: p, estimate, picks, places, in1, in2 })
    }

    /// The reorientation poses to try, best first: sampled (ReorientDiff) or the scored grid
    /// (ReorientBot).
    pub fn rank(
        &mut self,
        prep: &Prepared,
        catalogue: &world::Catalogue,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Vec<Pose>, Option<Samples>), String> {
        let err = |e: models::ModelError| e.to_string();
        let class = prep.perceived.target.ok_or("no target")?;
        let model = catalogue.model(class);
        let (picks, places) = (&prep.picks, &prep.places);
        match self.kind {
            Kind::ReorientDiff { .. } => {
                let n = self.sampler.samples;
                let eta1: Vec<[f32; 6]> = (0..n).map(|i| picks[i % picks.len()].to_array()).collect();
                let eta2: Vec<[f32; 6]> = (0..n).map(|i| places[i % places.len()].to_array()).collect();
                let noise = Noise::draw(&self.sampler, rng.next_u64());
                let req = Request {
                    phi: &prep.perceived.phi,
                    m1: &prep.in1,
                    m2: &prep.in2,
                    eta1: &eta1,
                    eta2: &eta2,
                };
                let mut sm =
                    SamplerModels { diffusion: &mut self.diffusion, m1: &mut self.m1, m2: &mut self.m2 };
                let samples = sample(&mut sm, &req, &self.sampler, &noise).map_err(err)?;
                let poses =
                    samples.order.iter().filter_map(|&i| on_table(model, &samples.poses[i])).collect();
                Ok((poses, Some(samples)))
            }
            Kind::ReorientBot => {
                let grid = table_grid(model);
                let q: Vec<[f32; 7]> = grid.iter().map(pose_to_array).collect();
                let eta1: Vec<[f32; 6]> = (0..q.len()).map(|i| picks[i % picks.len()].to_array()).collect();
                let eta2: Vec<[f32; 6]> = (0..q.len()).map(|i| places[i % places.len()].to_array()).collect();
                let s1 = self.m1.score(&prep.in1, &eta1, &q).map_err(err)?;
                let s2 = self.m2.score(&prep.in2, &eta2, &q).map_err(err)?;
                let best = models::sampler::rank(&s1, &s2, REORIENTBOT_BUDGET);
                Ok((best.into_iter().map(|i| grid[i]).collect(), None))
            }
        }
    }
}

impl Planner for LearnedPlanner {
    fn name(&self) -> &'static str {
        self.kind.name()
    }

    fn propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        self.note = None;
        self.stages = None;
        match self.try_propose(ctx, rng) {
            Ok(p) => p,
            Err(reason) => {
                self.note = Some(reason);
                Vec::new()
            }
        }
    }

    fn budget(&self) -> usize {
        match self.kind {
            Kind::ReorientDiff { .. } => self.sampler.keep,
            Kind::ReorientBot => REORIENTBOT_BUDGET,
        }
    }

    fn stages(&self) -> Option<StageTimes> {
        self.stages
    }

    fn note(&self) -> Option<String> {
        self.note.clone()
    }
}
