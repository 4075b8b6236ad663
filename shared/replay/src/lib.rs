//! camera-replay: publishes a scene set's frames, prompts and scene truths episode by episode
//! (the camera-replay process and `reorient play`). A world-side crate: it publishes the truth,
//! and the robot's processes do not depend on it.
//!
//! Modes: lock-step (the next episode when the outcome of this one arrives, the default), a
//! fixed rate, or the recorded capture times scaled by a speed factor. In lock-step an episode
//! whose outcome does not come within the timeout, or during which the launcher restarted a
//! process (a restart loses the work in flight), is abandoned and the replay moves on; the
//! summary lists such episodes, and so does the launcher's report.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bus::{LifecycleListener, Signal, Wake};
use msgs::{GraspSet, Header, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Topic};
use pipeline::clock::now_ns;
use record::SceneSetEntry;

use graph::{GraphError, Process, stamp};

/// When the next episode is published.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// When the current episode's outcome arrives.
    LockStep,
    /// Episodes per second.
    Rate(f64),
    /// The recorded capture times divided by this factor.
    Recorded(f64),
}

impl std::str::FromStr for Mode {
    type Err = String;

    /// `lock-step`, `rate:HZ` or `recorded:SPEED`.
    fn from_str(s: &str) -> Result<Self, String> {
        let number = |v: &str, what: &str| {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| format!("mode {s:?}: {what} {v:?} is not a positive number"))
        };
        match s.split_once(':') {
            None if s == "lock-step" => Ok(Mode::LockStep),
            Some(("rate", v)) => Ok(Mode::Rate(number(v, "rate")?)),
            Some(("recorded", v)) => Ok(Mode::Recorded(number(v, "speed")?)),
            _ => Err(format!("mode {s:?}: expected lock-step, rate:HZ or recorded:SPEED")),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Options {
    pub mode: Mode,
    /// Episodes to publish (0: the whole set once per repeat).
    pub episodes: usize,
    /// Passes over the set.
    pub repeat: usize,
    /// In lock-step, give up on an episode's outcome after this.
    pub episode_timeout: Duration,
    /// Numbering starts here (a replay into a running graph continues its numbering).
    pub first_episode: u64,
    /// Lock-step: publish the scene truth first and capture the frame only once the executor
    /// says its simulated world is built ([`bus::Signal::WorldReady`]), so that building the
    /// simulation is not counted as planning time. Needs an executor in the graph.
    pub wait_for_world: bool,
    /// Recorded stage outputs published after each frame in place of the stages that made
    /// them (`reorient replay --from`); empty for a camera alone.
    pub feed: Feed,
}

/// The stage outputs of a recorded run that can be fed: what perception, grasp and the
/// sampler publish, in pipeline order.
pub const FEEDABLE: [Topic; 3] = [Topic::SceneTask, Topic::GraspSet, Topic::PoseBatch];

/// Recorded stage outputs to publish in place of the stages that made them, by the recorded
/// episode id (a scene set's entries keep their run's ids).
#[derive(Clone, Debug, Default)]
pub struct Feed {
    topics: Vec<Topic>,
    by_episode: HashMap<u64, Vec<record::Message>>,
}

impl Feed {
    /// The messages of `topics` (each one of [`FEEDABLE`]) in `run`.
    pub fn of(run: &record::Recording, topics: &[Topic]) -> Result<Feed, GraphError> {
        if let Some(t) = topics.iter().find(|t| !FEEDABLE.contains(t)) {
            return Err(GraphError::Other(format!(
                "{} is not a stage output that can be fed",
                t.service_name()
            )));
        }
        let mut by_episode: HashMap<u64, Vec<record::Message>> = HashMap::new();
        for m in run.messages.iter().filter(|m| topics.contains(&m.topic)) {
            let header = msgs::header_of(&m.data)?;
            by_episode.entry(header.episode).or_default().push(m.clone());
        }
        Ok(Feed { topics: topics.to_vec(), by_episode })
    }

    /// Whether recorded `episode` has a message of every fed topic.
    pub fn covers(&self, episode: u64) -> bool {
        let got = self.by_episode.get(&episode).map_or(&[][..], Vec::as_slice);
        self.topics.iter().all(|t| got.iter().any(|m| m.topic == *t))
    }
}

/// The publishers of the fed topics.
struct Fed {
    tasks: Option<graph::Publisher<SceneTask>>,
    grasps: Option<graph::Publisher<GraspSet>>,
    batches: Option<graph::Publisher<PoseBatch>>,
}

impl Fed {
    fn new(process: &Process, feed: &Feed) -> Result<Fed, GraphError> {
        let has = |t| feed.topics.contains(&t);
        Ok(Fed {
            tasks: has(Topic::SceneTask).then(|| process.publisher(Topic::SceneTask)).transpose()?,
            grasps: has(Topic::GraspSet).then(|| process.publisher(Topic::GraspSet)).transpose()?,
            batches: has(Topic::PoseBatch).then(|| process.publisher(Topic::PoseBatch)).transpose()?,
        })
    }

    /// Publishes recorded episode `recorded`'s fed messages as episode `episode`, in pipeline
    /// order, carrying the new frame's capture time.
    fn publish(
        &self,
        feed: &Feed,
        recorded: u64,
        episode: u64,
        sequence: u64,
        capture_ns: u64,
    ) -> Result<(), GraphError> {
        let Some(messages) = feed.by_episode.get(&recorded) else {
            return Err(GraphError::Other(format!("recorded episode {recorded} has nothing to feed")));
        };
        let header = |h: &Header| {
            let mut h = *h;
            (h.episode, h.sequence, h.capture_ns) = (episode, sequence, capture_ns);
            (h.stage_start_ns, h.stage_end_ns) = (now_ns(), now_ns());
            h
        };
        for topic in FEEDABLE {
            let Some(m) = messages.iter().find(|m| m.topic == topic) else { continue };
            match topic {
                Topic::SceneTask => publish_fed(&self.tasks, &m.data, header)?,
                Topic::GraspSet => publish_fed(&self.grasps, &m.data, header)?,
                Topic::PoseBatch => publish_fed(&self.batches, &m.data, header)?,
                _ => {}
            }
        }
        Ok(())
    }
}

/// Publishes a recorded message's bytes with its header replaced.
fn publish_fed<T: msgs::Message + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    publisher: &Option<graph::Publisher<T>>,
    bytes: &[u8],
    header: impl Fn(&Header) -> Header,
) -> Result<(), GraphError> {
    let Some(publisher) = publisher else { return Ok(()) };
    // Checked before the loan, so that a bad message is never sent half-written.
    let h = header(&msgs::check_bytes::<T>(bytes)?);
    publisher.publish_in_place(|m| {
        // The whole recorded message, then its new header.
        msgs::copy_checked(m, bytes);
        *m.header_mut() = h;
    })?;
    Ok(())
}

/// What a replay did.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub published: u64,
    pub outcomes: u64,
    /// Episodes abandoned: no outcome within the timeout.
    pub timed_out: Vec<u64>,
    /// Episodes abandoned because a process was restarted while they ran.
    pub interrupted: Vec<u64>,
    /// Lock-step with `wait_for_world`: ms from publishing each truth to its world being ready.
    pub world_ms: Vec<f64>,
    /// Set when a termination signal stopped the replay early.
    pub terminated: bool,
}

/// The entries in publishing order: `episodes` of them (0: all), over `repeat` passes.
fn schedule(entries: &[SceneSetEntry], opts: &Options) -> Vec<usize> {
    let per_pass = if opts.episodes == 0 { entries.len() } else { opts.episodes };
    let total = if opts.episodes == 0 { per_pass * opts.repeat.max(1) } else { per_pass };
    (0..total).map(|i| i % entries.len().max(1)).collect()
}

/// Publishes `entries` into the graph of `process`.
pub fn replay(process: &Process, entries: &[SceneSetEntry], opts: &Options) -> Result<Summary, GraphError> {
    if entries.is_empty() {
        return Err(GraphError::Other("the scene set is empty".into()));
    }
    let frames = process.publisher::<RgbdFrame>(Topic::RgbdFrame)?;
    let prompts = process.publisher::<TaskPrompt>(Topic::TaskPrompt)?;
    let truths = process.publisher::<SceneTruth>(Topic::SceneTruth)?;
    let outcomes = process.subscriber::<Outcome>(Topic::Outcome)?;
    let _attached = process.waiter.attach(&outcomes)?;
    let lifecycle = LifecycleListener::new(&process.domain, &process.node)?;
    let fed = Fed::new(process, &opts.feed)?;
    process.ready()?;

    let mut summary = Summary::default();
    let start = Instant::now();
    let first_capture = entries[0].frame.header.capture_ns;
    for (n, &i) in schedule(entries, opts).iter().enumerate() {
        let entry = &entries[i];
        let episode = opts.first_episode + n as u64;
        // Pacing before publishing: the rate or the recorded timing.
        let due = match opts.mode {
            Mode::LockStep => None,
            Mode::Rate(hz) => Some(Duration::from_secs_f64(n as f64 / hz)),
            Mode::Recorded(speed) => {
                let dt = entry.frame.header.capture_ns.saturating_sub(first_capture) as f64 / 1e9;
                Some(Duration::from_secs_f64(dt / speed))
            }
        };
        if let Some(due) = due {
            while start.elapsed() < due {
                if process.wait(due - start.elapsed())? == Wake::Terminate {
                    summary.terminated = true;
                    return Ok(summary);
                }
                summary.outcomes += drain(&outcomes, None)?.0;
            }
        }
        let lock_step = opts.mode == Mode::LockStep;
        let deadline = Instant::now() + opts.episode_timeout;
        // Signals from before this episode (a restart it is not part of, old world-ready
        // signals) must not count for it.
        lifecycle.wait(Duration::ZERO)?;
        publish_truth(entry, episode, n as u64, &truths)?;
        if lock_step && opts.wait_for_world {
            let asked = Instant::now();
            match wait_for_world(process, &lifecycle, deadline)? {
                World::Ready => summary.world_ms.push(asked.elapsed().as_secs_f64() * 1e3),
                World::Interrupted => {
                    summary.interrupted.push(episode);
                    continue;
                }
                World::TimedOut => {
                    summary.timed_out.push(episode);
                    continue;
                }
                World::Terminate => {
                    summary.terminated = true;
                    return Ok(summary);
                }
            }
        }
        // Each topic numbers its own messages: an episode abandoned before its frame (its
        // world never got ready) publishes a truth and no frame, and that is no gap.
        let camera_sequence = summary.published;
        let capture_ns = publish_camera(entry, episode, camera_sequence, &frames, &prompts)?;
        if !opts.feed.topics.is_empty() {
            fed.publish(&opts.feed, entry.episode(), episode, camera_sequence, capture_ns)?;
        }
        summary.published += 1;
        if !lock_step {
            continue;
        }
        // Lock-step: wait for this episode's outcome.
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                summary.timed_out.push(episode);
                break;
            }
            let wake = process.wait(left.min(Duration::from_millis(200)))?;
            if wake == Wake::Terminate {
                summary.terminated = true;
                return Ok(summary);
            }
            let (got, found) = drain(&outcomes, Some(episode))?;
            summary.outcomes += got;
            if found {
                break;
            }
            if lifecycle.wait(Duration::ZERO)?.iter().any(|e| e.signal == Signal::Restarted) {
                summary.interrupted.push(episode);
                break;
            }
        }
    }
    // At a fixed rate the last outcomes are still on their way: wait for them (bounded).
    if opts.mode != Mode::LockStep {
        let deadline = Instant::now() + opts.episode_timeout;
        while summary.outcomes < summary.published && Instant::now() < deadline {
            if process.wait(Duration::from_millis(200))? == Wake::Terminate {
                summary.terminated = true;
                break;
            }
            summary.outcomes += drain(&outcomes, None)?.0;
        }
    }
    Ok(summary)
}

/// Reads every waiting outcome: how many, and whether `episode`'s was among them.
fn drain(outcomes: &bus::Subscriber<Outcome>, episode: Option<u64>) -> Result<(u64, bool), GraphError> {
    let mut n = 0;
    let mut found = false;
    while let Some(o) = outcomes.receive()? {
        o.header.check(Topic::Outcome)?;
        n += 1;
        found |= Some(o.header.episode) == episode;
    }
    Ok((n, found))
}

/// How waiting for the executor's world ended.
enum World {
    Ready,
    Interrupted,
    TimedOut,
    Terminate,
}

fn wait_for_world(
    process: &Process,
    lifecycle: &LifecycleListener,
    deadline: Instant,
) -> Result<World, GraphError> {
    loop {
        // On the listener itself: the process's waiter would drain its events unread.
        let left = deadline.saturating_duration_since(Instant::now());
        let events = lifecycle.wait(left.min(Duration::from_millis(100)))?;
        if events.iter().any(|e| e.signal == Signal::Restarted) {
            return Ok(World::Interrupted);
        }
        if events.iter().any(|e| e.signal == Signal::WorldReady) {
            return Ok(World::Ready);
        }
        if deadline <= Instant::now() {
            return Ok(World::TimedOut);
        }
        if process.wait(Duration::ZERO)? == Wake::Terminate {
            return Ok(World::Terminate);
        }
    }
}

/// The header of a message the camera publishes now.
fn camera_header(topic: Topic, episode: u64, sequence: u64, seed: u64) -> Header {
    let now = now_ns();
    stamp(topic, &Header::new(topic, episode, sequence, seed, now), sequence, now)
}

/// The episode's scene truth (for the executor's world and the recorder).
fn publish_truth(
    entry: &SceneSetEntry,
    episode: u64,
    sequence: u64,
    truths: &bus::Publisher<SceneTruth>,
) -> Result<(), GraphError> {
    truths.publish_in_place(|t| {
        *t = entry.truth;
        t.header = camera_header(Topic::SceneTruth, episode, sequence, entry.truth.header.seed);
    })?;
    Ok(())
}

/// The episode's prompt and frame, captured now: the planning clock starts here. Returns the
/// capture time.
fn publish_camera(
    entry: &SceneSetEntry,
    episode: u64,
    sequence: u64,
    frames: &bus::Publisher<RgbdFrame>,
    prompts: &bus::Publisher<TaskPrompt>,
) -> Result<u64, GraphError> {
    let header = camera_header(Topic::TaskPrompt, episode, sequence, entry.truth.header.seed);
    let capture_ns = header.capture_ns;
    // The prompt goes first: a subscriber holding a frame finds its prompt waiting.
    prompts.publish_in_place(|p| {
        *p = entry.prompt;
        p.header = header;
    })?;
    frames.publish_in_place(|f| {
        f.intrinsics = entry.frame.intrinsics;
        f.camera_pose = entry.frame.camera_pose;
        f.rgb.copy_from_slice(&entry.frame.rgb);
        f.depth.copy_from_slice(&entry.frame.depth);
        let input = Header::new(Topic::RgbdFrame, episode, sequence, entry.truth.header.seed, capture_ns);
        f.header = stamp(Topic::RgbdFrame, &input, sequence, capture_ns);
    })?;
    Ok(capture_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_parse_and_bad_ones_are_named() {
        assert_eq!("lock-step".parse::<Mode>(), Ok(Mode::LockStep));
        assert_eq!("rate:2.5".parse::<Mode>(), Ok(Mode::Rate(2.5)));
        assert_eq!("recorded:0.5".parse::<Mode>(), Ok(Mode::Recorded(0.5)));
        let err = "rate:-1".parse::<Mode>().expect_err("negative");
        assert!(err.contains("rate") && err.contains("-1"), "{err}");
        assert!("fast".parse::<Mode>().is_err());
    }
}
