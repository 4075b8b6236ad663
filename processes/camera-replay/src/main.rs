//! camera-replay: publishes a scene set's `rgbd_frame`, `task_prompt` and `scene_truth`
//! episode by episode (the `replay` crate), then exits: its end is the run's end.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use graph::Process;
use replay::{FEEDABLE, Feed, Mode, Options, replay};

#[derive(Parser)]
#[command(about = "The camera-replay process (started by `reorient launch`)")]
struct Args {
    /// A scene set (`reorient scenes`); a recorded run goes back in with `reorient replay` or
    /// `reorient play`.
    #[arg(long)]
    scenes: PathBuf,
    /// The world the graph runs in; the scene set's frames must have been taken in it.
    #[arg(long, default_value = "realistic")]
    world: world::Realism,
    /// lock-step, rate:HZ or recorded:SPEED.
    #[arg(long, default_value = "lock-step")]
    mode: Mode,
    /// Episodes to publish (0: the whole set).
    #[arg(long, default_value_t = 0)]
    episodes: usize,
    /// Passes over the set (when --episodes is 0).
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Lock-step: give up on an episode's outcome after this many ms.
    #[arg(long, env = "REORIENT_EPISODE_TIMEOUT_MS", default_value_t = 120_000)]
    episode_timeout_ms: u64,
    /// Lock-step: capture each frame right after publishing the scene truth instead of waiting
    /// for the executor's world (for a graph without an executor).
    #[arg(long)]
    no_world_wait: bool,
    /// A recorded run whose stage outputs of `--feed-topics` are published after each frame,
    /// in place of the stages that made them (`reorient replay --from`). Episodes are matched
    /// by the scene set's episode ids, which `reorient replay` keeps from the run.
    #[arg(long, requires = "feed_topics")]
    feed: Option<PathBuf>,
    /// Comma-separated: scene_task, grasp_set, pose_batch.
    #[arg(long, value_delimiter = ',', requires = "feed")]
    feed_topics: Vec<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("camera-replay", || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let set = record::open_scene_set(&args.scenes)?;
    check_world(&args.scenes, &set.metadata, args.world)?;
    let entries = record::entries_of(&set)?;
    let feed = match &args.feed {
        Some(run) => feed_of(run, &args.feed_topics)?,
        None => Feed::default(),
    };
    let process = Process::from_env()?;
    let opts = Options {
        mode: args.mode,
        episodes: args.episodes,
        repeat: args.repeat,
        episode_timeout: Duration::from_millis(args.episode_timeout_ms),
        first_episode: 1,
        wait_for_world: !args.no_world_wait,
        feed,
    };
    let s = replay(&process, &entries, &opts)?;
    let world = world_summary(&s.world_ms);
    println!(
        "camera-replay: {} episodes published, {} outcomes, {} timed out {:?}, {} interrupted {:?}{world}",
        s.published,
        s.outcomes,
        s.timed_out.len(),
        s.timed_out,
        s.interrupted.len(),
        s.interrupted
    );
    if s.terminated {
        anyhow::bail!("stopped by a signal before the scene set was done");
    }
    Ok(())
}

/// Refuses a scene set whose frames were taken in another world than the graph's.
fn check_world(
    scenes: &std::path::Path,
    metadata: &std::collections::BTreeMap<String, String>,
    world: world::Realism,
) -> anyhow::Result<()> {
    let theirs = world::Realism::of_metadata(metadata.get("world").map(String::as_str))
        .map_err(|e| anyhow::anyhow!("{}: metadata world: {e}", scenes.display()))?;
    if theirs != world {
        anyhow::bail!(
            "{}: its frames were taken in the {theirs} world, and this graph runs the {world} world; \
             make the scene set again with `reorient scenes --world {world}`, or launch with --world {theirs}",
            scenes.display()
        );
    }
    Ok(())
}

/// The stage outputs of `topics` (their names in launch files) recorded in `run`.
fn feed_of(run: &std::path::Path, topics: &[String]) -> anyhow::Result<Feed> {
    let topics = topics
        .iter()
        .map(|name| {
            msgs::Topic::by_name(name).filter(|t| FEEDABLE.contains(t)).ok_or_else(|| {
                let known: Vec<&str> = FEEDABLE.iter().map(|t| t.name()).collect();
                anyhow::anyhow!("--feed-topics {name:?}: expected one of {}", known.join(", "))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Feed::of(&record::read(run)?, &topics)?)
}

/// How long the executor took to build each world, when the replay waited for it.
fn world_summary(ms: &[f64]) -> String {
    match profile::Distribution::of(ms) {
        Some(d) => {
            format!(", the executor's world ready {:.0} ms (p50; max {:.0}) after each truth", d.p50, d.max)
        }
        None => String::new(),
    }
}
