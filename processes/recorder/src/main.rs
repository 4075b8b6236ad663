//! recorder: every message of every topic into an MCAP file, losslessly, plus Foxglove views
//! (images, heightmap, grasps, poses, transforms, outcomes, and the `/scene` each scene truth
//! regenerates: the record crate's doc lists the channels).
//!
//! Samples are copied out of shared memory into the writer thread's bounded queue
//! (`record::Recorder`), so file I/O never blocks a stage. Each topic's sequence numbers are
//! checked: a gap (a message the recorder never saw) is reported, never hidden. On SIGTERM the
//! subscribers are drained once more, the file is finished and the counts printed.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use graph::{GraphError, Process, Subscriber, Wake};
use iceoryx2::prelude::ZeroCopySend;
use msgs::{
    Execution, GraspSet, Message, MotionPlan, Observation, Outcome, PoseBatch, RgbdFrame, SceneTask,
    SceneTruth, TaskPrompt, Topic,
};
use pipeline::clock::now_ns;
use record::{Kind, Recorder, RecorderOptions};

#[derive(Parser)]
#[command(about = "The recorder process (started by `reorient launch`)")]
struct Args {
    /// The MCAP file to write.
    #[arg(long)]
    out: PathBuf,
    /// Skip the Foxglove view channels (the lossless channels are always written).
    #[arg(long)]
    no_foxglove: bool,
    /// key=value pairs for the recording's metadata (planner, launch file...).
    #[arg(long = "meta")]
    metadata: Vec<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("recorder", || run(&args))
}

/// Per-topic sequence tracking: a publisher numbers its messages 0, 1, 2...; a restarted one
/// starts again at 0.
#[derive(Default)]
struct Gaps {
    next: [Option<u64>; Topic::ALL.len()],
    missing: [u64; Topic::ALL.len()],
}

impl Gaps {
    fn see(&mut self, topic: Topic, sequence: u64) {
        let i = topic.index();
        if let Some(next) = self.next[i].filter(|&n| sequence > n) {
            let lost = sequence - next;
            self.missing[i] += lost;
            eprintln!(
                "recorder: {}: {lost} message(s) before sequence {sequence} never arrived",
                topic.service_name()
            );
        }
        self.next[i] = Some(sequence + 1);
    }
}

fn drain<T: Message + std::fmt::Debug + ZeroCopySend + 'static>(
    sub: &Subscriber<T>,
    recorder: &mut Recorder,
    gaps: &mut Gaps,
) -> anyhow::Result<usize> {
    let mut n = 0;
    while let Some(s) = sub.receive()? {
        let msg = record::Message::encode(&*s, now_ns());
        gaps.see(T::TOPIC, Message::header(&*s).sequence);
        recorder.record(msg)?;
        n += 1;
    }
    Ok(n)
}

fn run(args: &Args) -> anyhow::Result<()> {
    if args.out.as_os_str().is_empty() {
        anyhow::bail!("--out: no file given");
    }
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| GraphError::Other(format!("{}: {e}", dir.display())))?;
    }
    let mut metadata = Vec::new();
    for kv in &args.metadata {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| GraphError::Other(format!("--meta {kv:?}: expected key=value")))?;
        metadata.push((k.to_string(), v.to_string()));
    }
    let process = Process::from_env()?;
    metadata.push(("run".into(), process.env.run.clone()));
    let options = RecorderOptions {
        kind: Kind::Run,
        foxglove: !args.no_foxglove,
        queue: 64,
        metadata,
        flush_every: Duration::from_secs(1),
    };
    let mut recorder = Recorder::create(&args.out, options)?;
    let frames = process.subscriber::<RgbdFrame>(Topic::RgbdFrame)?;
    let prompts = process.subscriber::<TaskPrompt>(Topic::TaskPrompt)?;
    let truths = process.subscriber::<SceneTruth>(Topic::SceneTruth)?;
    let tasks = process.subscriber::<SceneTask>(Topic::SceneTask)?;
    let grasps = process.subscriber::<GraspSet>(Topic::GraspSet)?;
    let batches = process.subscriber::<PoseBatch>(Topic::PoseBatch)?;
    let outcomes = process.subscriber::<Outcome>(Topic::Outcome)?;
    let plans = process.subscriber::<MotionPlan>(Topic::MotionPlan)?;
    let executions = process.subscriber::<Execution>(Topic::Execution)?;
    let observations = process.subscriber::<Observation>(Topic::Observation)?;
    let _attached = [
        process.waiter.attach(&frames)?,
        process.waiter.attach(&prompts)?,
        process.waiter.attach(&truths)?,
        process.waiter.attach(&tasks)?,
        process.waiter.attach(&grasps)?,
        process.waiter.attach(&batches)?,
        process.waiter.attach(&outcomes)?,
        process.waiter.attach(&plans)?,
        process.waiter.attach(&executions)?,
        process.waiter.attach(&observations)?,
    ];
    process.ready()?;
    let mut gaps = Gaps::default();
    loop {
        let wake = process.wait(Duration::from_secs(1))?;
        // Pipeline order, so that a drain records an episode's messages in the order they were
        // published.
        loop {
            let n = drain(&prompts, &mut recorder, &mut gaps)?
                + drain(&truths, &mut recorder, &mut gaps)?
                + drain(&frames, &mut recorder, &mut gaps)?
                + drain(&tasks, &mut recorder, &mut gaps)?
                + drain(&grasps, &mut recorder, &mut gaps)?
                + drain(&batches, &mut recorder, &mut gaps)?
                + drain(&plans, &mut recorder, &mut gaps)?
                + drain(&executions, &mut recorder, &mut gaps)?
                + drain(&observations, &mut recorder, &mut gaps)?
                + drain(&outcomes, &mut recorder, &mut gaps)?;
            if n == 0 {
                break;
            }
        }
        if wake == Wake::Terminate {
            break;
        }
    }
    let counts = recorder.finish()?;
    eprintln!("recorder: {}\n{counts}", args.out.display());
    let missing: u64 = gaps.missing.iter().sum();
    if missing > 0 {
        anyhow::bail!("{missing} message(s) were published but never reached the recorder");
    }
    Ok(())
}
