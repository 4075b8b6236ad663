//! The process graph's stages run in one process, in the graph's order, on its messages and
//! with its seeds, without a transport: camera -> perception -> grasp -> sampler -> robot and
//! world (belief regime, joined by [`DirectLink`]) or the world planning on the truth (oracle
//! regime). `reorient episode` and `reorient eval` run the learned planners this way, so an
//! in-process episode is the graph's episode of the same scene, task and episode seed.

use episode::{Failure, Regime};
use msgs::{GraspSet, Header, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Topic};
use planner::{Kind, Ranker, Sight};
use scene::{Conditions, Scene};
use world::{Catalogue, Realism};

use pipeline::PipelineError;
use pipeline::clock::{now_ns, stamp};
use pipeline::robot::{Inputs, act};
use pipeline::stages::{Perception, Sampler, Upstream, grasp_set, no_target_reason};

use crate::camera::{render_frame, scene_truth, task_prompt};
use crate::oracle::Executor;
use crate::simulator::{DirectLink, WorldStage};

/// The graph's number for the one episode a local run holds.
const EPISODE: u64 = 1;

/// The learned stages of a graph, loaded once and run episode after episode.
pub struct LocalGraph {
    /// The perception stage (scene-task network, pose estimate).
    pub perception: Perception,
    /// The sampler stage (diffusion or grid, ranked by M1 and M2).
    pub sampler: Sampler,
    /// The world's planner on the truth (the oracle regime).
    executor: Executor,
}

/// One episode's messages, as the graph would have published them.
pub struct Messages {
    /// `rgbd_frame`, the camera's.
    pub frame: Box<RgbdFrame>,
    /// `task_prompt`, the camera's.
    pub prompt: Box<TaskPrompt>,
    /// `scene_truth`: the world side's alone.
    pub truth: Box<SceneTruth>,
    /// `scene_task`, perception's.
    pub task: Box<SceneTask>,
    /// `grasp_set`, the grasp stage's.
    pub grasps: Box<GraspSet>,
    /// `pose_batch`, the sampler's.
    pub batch: Box<PoseBatch>,
}

impl LocalGraph {
    /// The stages of planner `kind` on the models of `manifest`, `threads` intra-op threads
    /// per ONNX Runtime session (the processes' default is 1), knowing the objects of
    /// `catalogue`, in worlds drawn as `realism` says.
    pub fn open(
        kind: Kind,
        manifest: &models::Manifest,
        threads: usize,
        catalogue: &Catalogue,
        realism: Realism,
    ) -> Result<Self, PipelineError> {
        if !kind.runs_in_graph() {
            return Err(PipelineError::Stage(
                "reorientbot pairs each pose with a pick grasp, which a pose batch cannot carry: it runs in one process (reorient eval, reorient episode), not in the graph".into(),
            ));
        }
        Ok(LocalGraph {
            perception: Perception { sight: Sight::open(manifest, threads)?, catalogue: catalogue.clone() },
            sampler: Sampler { ranker: Ranker::open(kind, manifest, threads)?, catalogue: catalogue.clone() },
            // The sampler already cut its batch to its planner's budget.
            executor: Executor {
                catalogue: catalogue.clone(),
                planner: kind.name(),
                budget: msgs::MAX_POSES,
                realism,
            },
        })
    }

    /// The world the episodes are drawn in.
    pub fn realism(&self) -> Realism {
        self.executor.realism
    }

    /// The planner these stages are.
    pub fn kind(&self) -> Kind {
        self.sampler.kind()
    }

    /// The camera's messages and the upstream stages' (perception, grasp, sampler) for task
    /// `task_index` of `scene` with episode seed `seed`; each stage's header is stamped with
    /// its start and end, as the processes stamp theirs.
    pub fn upstream(
        &mut self,
        catalogue: &Catalogue,
        scene: &Scene,
        task_index: usize,
        seed: u64,
    ) -> Result<Messages, PipelineError> {
        let conditions = Conditions::draw(self.realism(), catalogue, scene, task_index, seed)?;
        let mut frame = msgs::zeroed::<RgbdFrame>();
        render_frame(catalogue, scene, &conditions, &mut frame, &mut Vec::new())?;
        let mut prompt = msgs::zeroed::<TaskPrompt>();
        task_prompt(scene, task_index, &mut prompt)?;
        let mut truth = msgs::zeroed::<SceneTruth>();
        scene_truth(scene, task_index, &mut truth)?;
        // The frame is captured once rendered: planning time runs from here.
        let capture_ns = now_ns();
        let input = Header::new(Topic::RgbdFrame, EPISODE, 0, seed, capture_ns);
        frame.header = stamp(Topic::RgbdFrame, &input, 0, capture_ns);
        prompt.header = stamp(Topic::TaskPrompt, &input, 0, capture_ns);
        truth.header = stamp(Topic::SceneTruth, &input, 0, capture_ns);

        let mut task = msgs::zeroed::<SceneTask>();
        let start = now_ns();
        self.perception.run(&frame, &prompt, &mut task)?;
        task.header = stamp(Topic::SceneTask, &frame.header, 0, start);

        let mut grasps = msgs::zeroed::<GraspSet>();
        let start = now_ns();
        // Why there are none is the robot's to find ("no grasps"), as in the graph.
        let _ = grasp_set(catalogue, &frame, &task, seed, &mut grasps)?;
        grasps.header = stamp(Topic::GraspSet, &task.header, 0, start);

        let mut batch = msgs::zeroed::<PoseBatch>();
        let start = now_ns();
        let _ = self.sampler.run(&task, &grasps, seed, &mut batch)?;
        batch.header = stamp(Topic::PoseBatch, &task.header, 0, start);
        Ok(Messages { frame, prompt, truth, task, grasps, batch })
    }

    /// Task `task_index` of `scene` with episode seed `seed`, start to end: the upstream
    /// stages, then in the belief regime the robot acting through the world stage, in the
    /// oracle regime the world planning the sampler's poses on the truth. The outcome is the
    /// robot's account with the world's judgement, as the graph's outcome message holds it.
    pub fn run(
        &mut self,
        catalogue: &Catalogue,
        scene: &Scene,
        task_index: usize,
        seed: u64,
        regime: Regime,
    ) -> Result<episode::Outcome, PipelineError> {
        let m = self.upstream(catalogue, scene, task_index, seed)?;
        let mut outcome = match regime {
            Regime::Belief => self.act(catalogue, scene, task_index, &m)?,
            Regime::Oracle => self.oracle(scene, &m)?,
        };
        outcome.seed = scene.seed;
        outcome.task_index = task_index;
        outcome.episode_seed = seed;
        outcome.placement = scene.task(task_index)?.placement;
        Ok(outcome)
    }

    /// The belief regime: the executor's robot against the world's stage, joined directly.
    fn act(
        &self,
        catalogue: &Catalogue,
        scene: &Scene,
        task_index: usize,
        m: &Messages,
    ) -> Result<episode::Outcome, PipelineError> {
        let mut stage = WorldStage::new(catalogue, self.realism());
        stage.begin_scene(EPISODE, scene, task_index, m.truth.header.seed)?;
        let mut link = DirectLink::new(&mut stage, m.task.header);
        let inputs =
            Inputs { frame: &m.frame, prompt: &m.prompt, task: &m.task, grasps: &m.grasps, batch: &m.batch };
        let mut robot = act(catalogue, self.kind(), &inputs, &mut link).map_err(PipelineError::Stage)?;
        let world =
            link.outcome.take().ok_or_else(|| PipelineError::Stage("the world gave no outcome".into()))?;
        let failure = world.failure.as_str("outcome.failure")?;
        robot.failure = if failure.is_empty() {
            None
        } else {
            Some(Failure::by_name(failure).ok_or_else(|| PipelineError::Field {
                field: "outcome.failure",
                problem: format!("{failure:?} is no failure's name"),
            })?)
        };
        robot.place_success = world.place_success != 0;
        robot.success = world.success != 0;
        robot.auc = world.auc.is_finite().then_some(world.auc);
        robot.facing_error_deg = world.facing_error_deg.is_finite().then_some(world.facing_error_deg);
        robot.sim_ms = stage.sim_ms();
        Ok(robot)
    }

    /// The oracle regime: the world process's executor on the sampler's poses. Its planning
    /// time, as the outcome message's, runs from the frame's capture.
    fn oracle(&self, scene: &Scene, m: &Messages) -> Result<episode::Outcome, PipelineError> {
        let reason = no_target_reason(&m.task);
        let up =
            Upstream { scene_task: m.task.header, grasp_set: m.grasps.header, pose_batch: *m.batch, reason };
        let mut out = msgs::zeroed::<msgs::Outcome>();
        let mut o = self.executor.run(scene, &m.truth, &up, m.task.header.capture_ns, now_ns(), &mut out)?;
        o.planning_ms = out.planning_ms.is_finite().then_some(out.planning_ms);
        Ok(o)
    }
}
