//! The oracle regime's executor: the world process plans the sampler's poses on the truth and
//! executes them in-process, an upper bound named as such wherever it is reported.

use episode::{GivenPlanner, Regime, StageTimes};
use msgs::{Header, Outcome, SceneTruth};
use pipeline::PipelineError;
use pipeline::clock::ms_between;
use pipeline::convert::{pose_of, text_lossy};
use pipeline::stages::Upstream;
use planner::Kind;
use scene::Scene;
use world::Catalogue;

use crate::run_episode;

/// The executor: the simulated world and robot. It regenerates the scene from the truth's seed
/// (the only stage that may), plans and executes the batch's poses in order.
pub struct Executor {
    /// The object models.
    pub catalogue: Catalogue,
    /// Name reported in outcomes.
    pub planner: &'static str,
    /// Most poses tried.
    pub budget: usize,
    /// The world each episode's is drawn from.
    pub realism: world::Realism,
}

impl Executor {
    /// The scene of a truth message.
    pub fn scene(&self, truth: &SceneTruth) -> Result<Scene, PipelineError> {
        let scene = Scene::generate(&self.catalogue, truth.scene_seed)?;
        scene.task(truth.task_index as usize)?;
        Ok(scene)
    }

    /// Runs the episode and fills `out`; `planning_ms` counts from the frame's capture
    /// (`capture_ns`) to the first executable plan, the executor's start being `start_ns`.
    pub fn run(
        &self,
        scene: &Scene,
        truth: &SceneTruth,
        up: &Upstream,
        capture_ns: u64,
        start_ns: u64,
        out: &mut Outcome,
    ) -> Result<episode::Outcome, PipelineError> {
        let poses = up
            .pose_batch
            .poses()
            .iter()
            .map(|p| pose_of(p, "pose_batch.poses"))
            .collect::<Result<Vec<_>, _>>()?;
        let stage = |h: &Header| ms_between(h.stage_start_ns, h.stage_end_ns);
        let mut planner = GivenPlanner {
            name: self.planner,
            poses,
            budget: self.budget,
            stages: Some(StageTimes {
                perception_ms: stage(&up.scene_task),
                grasps_ms: stage(&up.grasp_set),
                sampling_ms: stage(&up.pose_batch.header),
            }),
            note: up.reason.clone(),
            prefilter: Kind::by_name(self.planner).is_some_and(Kind::prefilter),
        };
        let o = run_episode(
            &self.catalogue,
            scene,
            truth.task_index as usize,
            &mut planner,
            truth.header.seed,
            Regime::Oracle,
            self.realism,
            None,
        )?;
        out.needs_reorientation = u8::from(o.needs_reorientation);
        out.reorient_success = u8::from(o.reorient_success);
        out.place_success = u8::from(o.place_success);
        out.success = u8::from(o.success);
        out.candidates_tried = o.candidates_tried as u32;
        out.reorientations = o.reorientations as u32;
        out.planning_ms = o.planning_ms.map_or(f64::NAN, |ms| ms_between(capture_ns, start_ns) + ms);
        out.auc = o.auc.unwrap_or(f32::NAN);
        out.facing_error_deg = o.facing_error_deg.unwrap_or(f32::NAN);
        out.failure = text_lossy(o.failure.map_or("", |f| f.name()));
        Ok(o)
    }
}
