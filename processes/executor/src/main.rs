//! executor: the robot. `rgbd_frame` + `task_prompt` + `scene_task` + `grasp_set` +
//! `pose_batch` -> `motion_plan` requests to the world process, answered on `execution` and
//! `observation`. It never reads `scene_truth`: it plans from its belief
//! (`pipeline::robot::belief_of_messages`: perception's target, estimated pose, mask and
//! placement, the grasps, obstacles from the frame's depth) with `episode::Robot`, the batch's
//! poses in order, and ends each episode with its account, which the world turns into the
//! outcome. Planning time counts from the frame's capture, carried by the scene task's header.
//!
//! With `--regime oracle` the world process plans from the truth instead, and this process
//! only waits.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use episode::Regime;
use graph::{GraphError, Process, Publisher, Subscriber, Wake, stamp};
use msgs::{
    Execution, GraspSet, Header, MotionPlan, Observation, PoseBatch, RgbdFrame, SceneTask, TaskPrompt, Topic,
};
use pipeline::PipelineError;
use pipeline::clock::now_ns;
use pipeline::join::Gather;
use pipeline::robot::{Answer, Inputs, Link, act, frame_of_observation};
use planner::Kind;

#[derive(Parser)]
#[command(about = "The executor process, the robot (started by `reorient launch`)")]
struct Args {
    /// The planner whose poses arrive (named in outcomes).
    #[arg(long, default_value = "reorientdiff")]
    planner: String,
    /// belief: plan from what perception saw; oracle: leave planning to the world process.
    #[arg(long, default_value = "belief")]
    regime: Regime,
    /// How long to wait for the world's answer to a request, ms.
    #[arg(long, default_value_t = 60_000)]
    answer_timeout_ms: u64,
}

#[derive(Default)]
struct Parts {
    frame: Option<Box<RgbdFrame>>,
    prompt: Option<TaskPrompt>,
    task: Option<Box<SceneTask>>,
    grasps: Option<GraspSet>,
    batch: Option<PoseBatch>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("executor", || run(&args))
}

fn run(args: &Args) -> Result<(), GraphError> {
    let kind = Kind::by_name(&args.planner)
        .ok_or_else(|| GraphError::Other(format!("--planner {:?} is not a learned planner", args.planner)))?;
    let process = Process::from_env()?;
    if args.regime == Regime::Oracle {
        // The waiter needs an attachment to sleep on; the batches are the world's to act on.
        let batches = process.subscriber::<PoseBatch>(Topic::PoseBatch)?;
        let _a = process.waiter.attach(&batches)?;
        process.ready()?;
        while process.wait(Duration::from_secs(1))? != Wake::Terminate {
            while batches.receive()?.is_some() {}
        }
        return Ok(());
    }
    let catalogue = world::Catalogue::builtin();
    let frames = process.subscriber::<RgbdFrame>(Topic::RgbdFrame)?;
    let prompts = process.subscriber::<TaskPrompt>(Topic::TaskPrompt)?;
    let tasks = process.subscriber::<SceneTask>(Topic::SceneTask)?;
    let grasps = process.subscriber::<GraspSet>(Topic::GraspSet)?;
    let batches = process.subscriber::<PoseBatch>(Topic::PoseBatch)?;
    let executions = process.subscriber::<Execution>(Topic::Execution)?;
    let observations = process.subscriber::<Observation>(Topic::Observation)?;
    let requests = process.publisher::<MotionPlan>(Topic::MotionPlan)?;
    let _a = process.waiter.attach(&frames)?;
    let _b = process.waiter.attach(&prompts)?;
    let _c = process.waiter.attach(&tasks)?;
    let _d = process.waiter.attach(&grasps)?;
    let _e = process.waiter.attach(&batches)?;
    let _f = process.waiter.attach(&executions)?;
    let _g = process.waiter.attach(&observations)?;
    process.ready()?;
    let mut gather = Gather::<Parts>::default();
    let mut episodes = 0;
    // motion_plan's sequence numbers, over the whole run (the recorder checks for gaps).
    let sequence = std::cell::Cell::new(0u64);
    loop {
        if process.wait(Duration::from_secs(1))? == Wake::Terminate {
            eprintln!("executor: {episodes} episodes acted on");
            return Ok(());
        }
        while let Some(f) = frames.receive()? {
            f.header.check(Topic::RgbdFrame)?;
            if let Some(p) = gather.parts(f.header.episode) {
                p.frame = Some(msgs::from_bytes(msgs::bytes_of(&*f))?);
            }
        }
        while let Some(t) = prompts.receive()? {
            t.header.check(Topic::TaskPrompt)?;
            if let Some(p) = gather.parts(t.header.episode) {
                p.prompt = Some(*t);
            }
        }
        while let Some(t) = tasks.receive()? {
            t.header.check(Topic::SceneTask)?;
            if let Some(p) = gather.parts(t.header.episode) {
                p.task = Some(msgs::from_bytes(msgs::bytes_of(&*t))?);
            }
        }
        while let Some(g) = grasps.receive()? {
            g.header.check(Topic::GraspSet)?;
            if let Some(p) = gather.parts(g.header.episode) {
                p.grasps = Some(*g);
            }
        }
        while let Some(b) = batches.receive()? {
            b.header.check(Topic::PoseBatch)?;
            if let Some(p) = gather.parts(b.header.episode) {
                p.batch = Some(*b);
            }
        }
        // Answers outside a request are stale (an episode given up on): said, not used.
        while let Some(e) = executions.receive()? {
            eprintln!(
                "executor: episode {}: an answer to step {} came after it was given up",
                e.header.episode, e.step
            );
        }
        while let Some(o) = observations.receive()? {
            eprintln!(
                "executor: episode {}: a frame for step {} came after it was given up",
                o.header.episode, o.step
            );
        }
        for e in gather.abandoned.drain(..) {
            eprintln!("executor: episode {e} abandoned: a newer episode arrived before all its inputs");
        }
        for e in gather.late.drain(..) {
            eprintln!("executor: episode {e}: late input dropped");
        }
        let complete = |p: &Parts| {
            p.frame.is_some()
                && p.prompt.is_some()
                && p.task.is_some()
                && p.grasps.is_some()
                && p.batch.is_some()
        };
        let Some((episode, parts)) = gather.take_if(complete) else { continue };
        let (Some(frame), Some(prompt), Some(task), Some(grasp_set), Some(batch)) =
            (parts.frame, parts.prompt, parts.task, parts.grasps, parts.batch)
        else {
            continue;
        };
        let link = BusLink {
            process: &process,
            requests: &requests,
            executions: &executions,
            observations: &observations,
            header: task.header,
            timeout: Duration::from_millis(args.answer_timeout_ms),
            sequence: &sequence,
        };
        let inputs =
            Inputs { frame: &frame, prompt: &prompt, task: &task, grasps: &grasp_set, batch: &batch };
        if let Err(e) = act(&catalogue, kind, &inputs, link) {
            eprintln!("executor: episode {episode}: {e}");
        }
        episodes += 1;
    }
}

/// The bus to the world: a request published on `motion_plan`, its answer awaited on
/// `execution` or `observation` (matched by episode and step).
struct BusLink<'a> {
    process: &'a Process,
    requests: &'a Publisher<MotionPlan>,
    executions: &'a Subscriber<Execution>,
    observations: &'a Subscriber<Observation>,
    /// The scene task's: episode, seed and capture time for the requests' headers.
    header: Header,
    timeout: Duration,
    /// The next request's sequence number.
    sequence: &'a std::cell::Cell<u64>,
}

impl BusLink<'_> {
    fn send(&mut self, msg: &mut MotionPlan) -> Result<(), String> {
        msg.header.sequence = self.sequence.get();
        self.sequence.set(self.sequence.get() + 1);
        self.requests
            .publish_in_place(|m| msgs::copy_checked(m, msgs::bytes_of(msg)))
            .map(|_| ())
            .map_err(|e| format!("publishing motion_plan: {e}"))
    }
}

impl Link for BusLink<'_> {
    fn request(
        &mut self,
        fill: &mut dyn FnMut(&mut MotionPlan) -> Result<(), PipelineError>,
    ) -> Result<Answer, String> {
        let start = now_ns();
        let mut msg = msgs::zeroed::<MotionPlan>();
        fill(&mut msg).map_err(|e| format!("motion plan: {e}"))?;
        msg.header = stamp(Topic::MotionPlan, &self.header, 0, start);
        self.send(&mut msg)?;
        let (episode, step) = (self.header.episode, msg.step);
        let deadline = Instant::now() + self.timeout;
        loop {
            while let Some(e) = self.executions.receive().map_err(|e| e.to_string())? {
                e.header.check(Topic::Execution).map_err(|e| e.to_string())?;
                if e.header.episode == episode && e.step == step {
                    return Ok(Answer::Done(Box::new(*e)));
                }
                eprintln!(
                    "executor: episode {episode}: an answer to episode {} step {} ignored",
                    e.header.episode, e.step
                );
            }
            while let Some(o) = self.observations.receive().map_err(|e| e.to_string())? {
                o.header.check(Topic::Observation).map_err(|e| e.to_string())?;
                if o.header.episode == episode && o.step == step {
                    return Ok(Answer::Frame(frame_of_observation(&o).map_err(|e| e.to_string())?));
                }
                eprintln!(
                    "executor: episode {episode}: a frame of episode {} step {} ignored",
                    o.header.episode, o.step
                );
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(format!(
                    "no answer from the world to step {step} within {} ms",
                    self.timeout.as_millis()
                ));
            }
            if self.process.wait(left.min(Duration::from_secs(1))).map_err(|e| e.to_string())?
                == Wake::Terminate
            {
                return Err("shutting down".into());
            }
        }
    }

    fn finish(&mut self, fill: &mut dyn FnMut(&mut MotionPlan)) -> Result<(), String> {
        let start = now_ns();
        let mut msg = msgs::zeroed::<MotionPlan>();
        fill(&mut msg);
        msg.header = stamp(Topic::MotionPlan, &self.header, 0, start);
        self.send(&mut msg)
    }
}
