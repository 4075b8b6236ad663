//! world: the simulator and judge, the only robot-facing process that reads `scene_truth`.
//!
//! Belief regime (the default): the scene is built from the truth's seed as soon as the truth
//! arrives, and the world signals `WorldReady` (lock-step camera replay captures the frame only
//! then, so building the simulation is not planning time). It then answers the robot's
//! `motion_plan` requests (`simworld::simulator::WorldStage`): executes plans in physics
//! (`execution`), renders the frames asked for (`observation`), judges the placement, and on
//! the robot's finish publishes the `outcome`.
//!
//! Oracle regime (`--regime oracle`): the world plans as well, from the truth: the batch's
//! poses are planned and executed in order in-process (`simworld::oracle::Executor`), an upper
//! bound no robot reaches. Planning time counts from the frame's capture, carried by the scene
//! task's header.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use episode::Regime;
use graph::{GraphError, Process, stamp};
use msgs::{GraspSet, Header, MotionPlan, Outcome, PoseBatch, SceneTask, SceneTruth, Topic};
use pipeline::clock::now_ns;
use pipeline::convert::text_lossy;
use pipeline::join::Gather;
use pipeline::stages::Upstream;
use planner::Kind;
use scene::Scene;
use simworld::oracle::Executor;
use simworld::simulator::{Reply, WorldStage, fill_observation};

#[derive(Parser)]
#[command(about = "The world process (started by `reorient launch`)")]
struct Args {
    /// The planner whose poses arrive (named in outcomes).
    #[arg(long, default_value = "reorientdiff")]
    planner: String,
    /// belief: answer the robot's requests; oracle: plan from the truth as well.
    #[arg(long, default_value = "belief")]
    regime: Regime,
    /// realistic: each episode's camera, calibration and physics drawn from its seed; ideal:
    /// the robot's exact twin.
    #[arg(long, default_value = "realistic")]
    world: world::Realism,
}

#[derive(Default)]
struct Parts {
    truth: Option<SceneTruth>,
    scene: Option<Result<Scene, String>>,
    task: Option<(Header, Option<String>)>,
    grasps: Option<Header>,
    batch: Option<PoseBatch>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("world", || match args.regime {
        Regime::Belief => serve(args.world),
        Regime::Oracle => oracle(&args),
    })
}

/// The belief regime: the robot's requests answered.
fn serve(realism: world::Realism) -> Result<(), GraphError> {
    let process = Process::from_env()?;
    let catalogue = world::Catalogue::builtin();
    let mut stage = WorldStage::new(&catalogue, realism);
    let truths = process.subscriber::<SceneTruth>(Topic::SceneTruth)?;
    let requests = process.subscriber::<MotionPlan>(Topic::MotionPlan)?;
    let executions = process.publisher::<msgs::Execution>(Topic::Execution)?;
    let observations = process.publisher::<msgs::Observation>(Topic::Observation)?;
    let outcomes = process.publisher::<Outcome>(Topic::Outcome)?;
    let _a = process.waiter.attach(&truths)?;
    let _b = process.waiter.attach(&requests)?;
    process.ready()?;
    // Sequence numbers per topic over the whole run (the recorder checks for gaps).
    let (mut finished, mut answered, mut looked) = (0, 0, 0);
    loop {
        if process.wait(Duration::from_secs(1))? == graph::Wake::Terminate {
            eprintln!("world: {finished} episodes judged");
            return Ok(());
        }
        while let Some(t) = truths.receive()? {
            t.header.check(Topic::SceneTruth)?;
            if let Err(e) = stage.begin(&t) {
                // The robot's requests for it are refused, and its finish gets a failed outcome.
                eprintln!("world: episode {}: {e}", t.header.episode);
            }
            process.world_ready()?;
        }
        while let Some(r) = requests.receive()? {
            r.header.check(Topic::MotionPlan)?;
            let start = now_ns();
            match stage.handle(&r) {
                Reply::Execution(e) => {
                    executions.publish_in_place(|m| {
                        *m = *e;
                        m.header = stamp(Topic::Execution, &r.header, answered, start);
                    })?;
                    answered += 1;
                }
                Reply::Observation { frame, intrinsics, camera_pose } => {
                    observations.publish_in_place(|m| {
                        fill_observation(&frame, intrinsics, camera_pose, &r, m);
                        m.header = stamp(Topic::Observation, &r.header, looked, start);
                    })?;
                    looked += 1;
                }
                Reply::Superseded(why) => eprintln!("{why}: its finish publishes no outcome"),
                Reply::Outcome(o) => {
                    outcomes.publish_in_place(|m| {
                        *m = *o;
                        m.header = stamp(Topic::Outcome, &r.header, finished, start);
                    })?;
                    finished += 1;
                }
            }
        }
    }
}

/// The oracle regime: planning on the truth, in this process.
fn oracle(args: &Args) -> Result<(), GraphError> {
    let kind = Kind::by_name(&args.planner)
        .ok_or_else(|| GraphError::Other(format!("--planner {:?} is not a learned planner", args.planner)))?;
    let process = Process::from_env()?;
    // The sampler already cut its batch to its planner's budget.
    let exec = Executor {
        catalogue: world::Catalogue::builtin(),
        planner: kind.name(),
        budget: msgs::MAX_POSES,
        realism: args.world,
    };
    let truths = process.subscriber::<SceneTruth>(Topic::SceneTruth)?;
    let tasks = process.subscriber::<SceneTask>(Topic::SceneTask)?;
    let grasps = process.subscriber::<GraspSet>(Topic::GraspSet)?;
    let batches = process.subscriber::<PoseBatch>(Topic::PoseBatch)?;
    let outcomes = process.publisher::<Outcome>(Topic::Outcome)?;
    let _a = process.waiter.attach(&truths)?;
    let _b = process.waiter.attach(&tasks)?;
    let _c = process.waiter.attach(&batches)?;
    let _d = process.waiter.attach(&grasps)?;
    process.ready()?;
    let mut gather = Gather::<Parts>::default();
    let mut sequence = 0;
    loop {
        if process.wait(Duration::from_secs(1))? == graph::Wake::Terminate {
            eprintln!("world: {sequence} episodes executed on the truth");
            return Ok(());
        }
        while let Some(t) = truths.receive()? {
            t.header.check(Topic::SceneTruth)?;
            if let Some(p) = gather.parts(t.header.episode) {
                p.truth = Some(*t);
                p.scene = Some(exec.scene(&t).map_err(|e| e.to_string()));
            }
            // Built (or failed, which the outcome will say): the camera may capture.
            process.world_ready()?;
        }
        while let Some(t) = tasks.receive()? {
            t.header.check(Topic::SceneTask)?;
            let reason = pipeline::stages::no_target_reason(&t);
            if let Some(p) = gather.parts(t.header.episode) {
                p.task = Some((t.header, reason));
            }
        }
        while let Some(g) = grasps.receive()? {
            g.header.check(Topic::GraspSet)?;
            if let Some(p) = gather.parts(g.header.episode) {
                p.grasps = Some(g.header);
            }
        }
        while let Some(b) = batches.receive()? {
            b.header.check(Topic::PoseBatch)?;
            if let Some(p) = gather.parts(b.header.episode) {
                p.batch = Some(*b);
            }
        }
        for e in gather.abandoned.drain(..) {
            eprintln!("world: episode {e} abandoned: a newer episode arrived before all its inputs");
        }
        for e in gather.late.drain(..) {
            eprintln!("world: episode {e}: late input dropped");
        }
        let Some((episode, parts)) = gather
            .take_if(|p| p.truth.is_some() && p.task.is_some() && p.grasps.is_some() && p.batch.is_some())
        else {
            continue;
        };
        let (Some(truth), Some(scene), Some((task_header, reason)), Some(grasp_header), Some(batch)) =
            (parts.truth, parts.scene, parts.task, parts.grasps, parts.batch)
        else {
            continue;
        };
        let start = now_ns();
        let up = Upstream { scene_task: task_header, grasp_set: grasp_header, pose_batch: batch, reason };
        let mut failed = None;
        outcomes.publish_in_place(|o| {
            let result = scene.map_err(GraphError::Other).and_then(|scene| {
                exec.run(&scene, &truth, &up, task_header.capture_ns, start, o).map_err(GraphError::from)
            });
            if let Err(e) = result {
                o.failure = text_lossy(&format!("world: {e}"));
                o.planning_ms = f64::NAN;
                failed = Some(e);
            }
            // From the scene task's header: the capture time is the frame's.
            o.header = stamp(Topic::Outcome, &task_header, sequence, start);
        })?;
        if let Some(e) = failed {
            eprintln!("world: episode {episode}: {e}");
        }
        sequence += 1;
    }
}
