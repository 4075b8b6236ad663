//! `reorient replay RUN.mcap [--verify]`: re-runs a recorded run through the process graph and
//! compares what the processes publish with what they published then.
//!
//! The run's camera inputs (frames, prompts, scene truths) become a scene set that
//! camera-replay publishes in lock-step, under the same episode ids and seeds, to the planner
//! named in the run's metadata. Every stage is a function of its inputs and seeds, so every
//! message must come out byte-identical, timestamps and `Outcome.planning_ms` aside. Episodes
//! a restart interrupted in the recorded run are re-run but not compared.

use std::path::Path;

use anyhow::Context;
use launch::Config;
use msgs::Topic;
use record::Kind;

use super::launch::{RunOptions, RunReport, run_graph};
use crate::cli::ReplayArgs;

/// What a replay found.
pub struct Verdict {
    pub report: RunReport,
    /// The topics whose messages differ (empty: identical).
    pub differences: Vec<record::TopicDiff>,
    /// Messages compared per topic.
    pub compared: Vec<(Topic, usize)>,
    /// Episodes without an outcome in the recording (a restart or the recorder's death cut them
    /// short): not compared.
    pub unfinished: Vec<u64>,
    /// Episodes whose recorded outcome is the world's refusal (`world_refused`: a world
    /// restarted mid-episode held no scene for it): not compared, the replay's world holding
    /// one.
    pub refused: Vec<u64>,
}

/// Re-runs `run` through the graph of `launch_file`, recording to `out`, and compares. The
/// recorded messages of `fed` (stage outputs, in pipeline order) are published in place of the
/// processes that made them, which do not run.
pub fn replay(
    run: &Path,
    launch_file: &Path,
    out: &Path,
    fed: &[Topic],
    verbose: bool,
) -> anyhow::Result<Verdict> {
    let recorded = record::read(run)?;
    if recorded.kind != Kind::Run {
        anyhow::bail!("{}: not a recorded run (kind \"{}\")", run.display(), recorded.kind);
    }
    let planner = recorded
        .metadata
        .get("planner")
        .with_context(|| format!("{}: the run's metadata names no planner", run.display()))?
        .clone();
    // Runs recorded before the robot and the world were separate processes were the oracle's.
    let regime: episode::Regime = match recorded.metadata.get("regime") {
        None => episode::Regime::Oracle,
        Some(r) => {
            r.parse().map_err(|e: String| anyhow::anyhow!("{}: metadata regime: {e}", run.display()))?
        }
    };
    let world = world::Realism::of_metadata(recorded.metadata.get("world").map(String::as_str))
        .map_err(|e| anyhow::anyhow!("{}: metadata world: {e}", run.display()))?;
    // A recorder killed mid-run may have kept an episode's scene truth but not its frame: the
    // inputs are the episodes whose frame it has.
    let framed: Vec<u64> = recorded
        .by_topic(Topic::RgbdFrame)
        .filter_map(|m| msgs::header_of(&m.data).ok())
        .map(|h| h.episode)
        .collect();
    // Fed stage outputs: only the episodes that have every one of them can be replayed so.
    let feed = ::replay::Feed::of(&recorded, fed)?;
    let replayable = |e: u64| framed.contains(&e) && feed.covers(e);
    // An episode without its frame (the first one included) is left out: camera-replay numbers
    // the replay's episodes 1, 2, ... and `with_episode_ids` gives them the recorded ids back.
    let entries = record::entries_of(&recorded.only_episodes(replayable))?;

    let dir = out.parent().unwrap_or(Path::new("."));
    let scenes =
        dir.join(format!("{}.inputs.mcap", out.file_stem().map_or("replay".into(), |s| s.to_string_lossy())));
    let meta = [
        ("replay_of".to_string(), run.display().to_string()),
        ("world".to_string(), world.name().to_string()),
    ];
    record::write_scene_set(&scenes, &entries, &meta)?;

    let config = feeding(Config::load(launch_file)?, run, fed)?;
    let opts = RunOptions {
        episodes: entries.len(),
        record: Some(std::path::absolute(out)?),
        planner,
        regime,
        world,
        scenes: std::path::absolute(&scenes)?,
        no_camera: false,
        host: None,
        run: None,
        live: None,
        live_host: None,
        verbose,
        progress: None,
    };
    let report = run_graph(config, &opts)?;
    let _ = std::fs::remove_file(&scenes);
    if report.failed {
        anyhow::bail!("the replay's graph failed (see above)");
    }
    let replayed = record::read(out)?;
    // camera-replay numbers the episodes it publishes 1, 2, ...: give the replay's messages the
    // recorded ids back (they differ when an episode had no frame to replay).
    let ids: Vec<u64> = entries.iter().map(|e| e.episode()).collect();
    let replayed = with_episode_ids(&replayed, &ids);
    let rerun = rerun_topics(fed);
    let (differences, compared, unfinished, refused) = compare_finished(&recorded, &replayed, &rerun)?;
    Ok(Verdict { report, differences, compared, unfinished, refused })
}

/// The topics a replay fed from the recording `--from` implies: those before `from` and
/// `from` itself, among the stage outputs (rgbd_frame: none).
pub fn fed_topics(from: Topic) -> anyhow::Result<Vec<Topic>> {
    use ::replay::FEEDABLE;
    if from == Topic::RgbdFrame {
        return Ok(Vec::new());
    }
    let Some(at) = FEEDABLE.iter().position(|&t| t == from) else {
        anyhow::bail!("--from {}: expected rgbd_frame, scene_task, grasp_set or pose_batch", from.name());
    };
    Ok(FEEDABLE[..=at].to_vec())
}

/// What a replay that feeds `fed` re-runs and compares: the stage outputs after them.
fn rerun_topics(fed: &[Topic]) -> Vec<Topic> {
    let camera = [Topic::RgbdFrame, Topic::TaskPrompt, Topic::SceneTruth];
    Topic::ALL.into_iter().filter(|t| fed.is_empty() || !(camera.contains(t) || fed.contains(t))).collect()
}

/// `config` with camera-replay also publishing the recorded messages of `fed` from `run`, and
/// without the processes that would publish them.
fn feeding(mut config: Config, run: &Path, fed: &[Topic]) -> anyhow::Result<Config> {
    if fed.is_empty() {
        return Ok(config);
    }
    let run = std::path::absolute(run)?;
    let names: Vec<&str> = fed.iter().map(|t| t.name()).collect();
    let Some(camera) = config.processes.iter_mut().find(|p| p.name == super::launch::CAMERA) else {
        anyhow::bail!(
            "the launch file has no {} process to feed the recorded messages",
            super::launch::CAMERA
        );
    };
    camera.args.extend(["--feed".into(), run.display().to_string(), "--feed-topics".into(), names.join(",")]);
    camera.publishes.extend_from_slice(fed);
    let skipped: Vec<String> = config
        .processes
        .iter()
        .filter(|p| p.name != super::launch::CAMERA && !p.publishes.is_empty())
        .filter(|p| p.publishes.iter().all(|t| fed.contains(t)))
        .map(|p| p.name.clone())
        .collect();
    for name in &skipped {
        config = super::launch::without_process(config, name)?;
    }
    Ok(config)
}

/// `rec` with episode `k` (1-based) of its messages renamed `ids[k - 1]`.
fn with_episode_ids(rec: &record::Recording, ids: &[u64]) -> record::Recording {
    let at = std::mem::offset_of!(msgs::Header, episode);
    let mut renamed = rec.clone();
    for m in &mut renamed.messages {
        let Ok(header) = msgs::header_of(&m.data) else { continue };
        let Some(&id) = (header.episode as usize).checked_sub(1).and_then(|k| ids.get(k)) else { continue };
        if let Some(field) = m.data.get_mut(at..at + 8) {
            field.copy_from_slice(&id.to_ne_bytes());
        }
    }
    renamed
}

/// Compares the episodes the recorded run finished (those with an outcome). An episode a
/// restart interrupted, or the recorder's death cut short, is re-run but not compared: its
/// recording stops where the process died. So is one whose outcome is the world's refusal: a
/// world restarted in its middle had no scene for it and failed it (after the launcher had
/// counted it interrupted), where the replay's world holds its scene throughout. Returns the
/// differences, the messages compared per topic, the episodes cut short and those refused.
type Compared = (Vec<record::TopicDiff>, Vec<(Topic, usize)>, Vec<u64>, Vec<u64>);

fn compare_finished(
    recorded: &record::Recording,
    replayed: &record::Recording,
    topics: &[Topic],
) -> anyhow::Result<Compared> {
    let refused: Vec<u64> = recorded
        .of::<msgs::Outcome>()?
        .iter()
        .filter(|o| o.failure.lossy() == episode::Failure::WorldRefused.name())
        .map(|o| o.header.episode)
        .collect();
    let finished: Vec<u64> =
        recorded.finished_episodes().into_iter().filter(|e| !refused.contains(e)).collect();
    let mut unfinished: Vec<u64> = recorded
        .messages
        .iter()
        .filter_map(|m| msgs::header_of(&m.data).ok())
        .map(|h| h.episode)
        .filter(|e| !finished.contains(e) && !refused.contains(e))
        .collect();
    unfinished.sort_unstable();
    unfinished.dedup();
    let c = record::compare_episodes(recorded, replayed, topics, &finished);
    let compared = topics.iter().map(|&t| (t, c.a.by_topic(t).count())).collect();
    Ok((c.differences, compared, unfinished, refused))
}

pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    let out = match &args.out {
        Some(p) => p.clone(),
        None => std::env::temp_dir().join(format!("reorient-replay-{}.mcap", std::process::id())),
    };
    let from =
        msgs::Topic::by_name(&args.from).with_context(|| format!("--from {}: not a topic", args.from))?;
    let fed = fed_topics(from)?;
    let v = replay(&args.run, &args.launch, &out, &fed, true);
    if args.out.is_none() {
        let _ = std::fs::remove_file(&out);
    }
    let v = v?;
    print!("{}", launch::watch::summary(&v.report));
    println!();
    println!("| topic | messages | identical |");
    println!("|---|---|---|");
    for (topic, n) in &v.compared {
        let same = !v.differences.iter().any(|d| d.topic == *topic);
        println!("| {} | {n} | {} |", topic.service_name(), if same { "yes" } else { "NO" });
    }
    if args.out.is_some() {
        println!("replay recorded to {}", out.display());
    }
    if !fed.is_empty() {
        let names = |ts: &[Topic]| ts.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ");
        let compared: Vec<Topic> = v.compared.iter().map(|(t, _)| *t).collect();
        println!("fed from the recording: {}; re-ran and compared: {}", names(&fed), names(&compared));
    }
    if !v.unfinished.is_empty() {
        println!(
            "episodes {:?} have no outcome in the recording (cut short): not compared; sequence numbers not compared",
            v.unfinished
        );
    }
    if !v.refused.is_empty() {
        println!(
            "episodes {:?} ended with the world's refusal (world_refused: a world restarted mid-episode held no \
             scene for them): not compared",
            v.refused
        );
    }
    if v.differences.is_empty() {
        println!(
            "replay of {}: every message identical (timestamps and planning_ms aside)",
            args.run.display()
        );
        return Ok(());
    }
    for d in &v.differences {
        println!("differs: {d}");
    }
    if args.verify {
        anyhow::bail!("{} topics differ from the recording", v.differences.len());
    }
    Ok(())
}
