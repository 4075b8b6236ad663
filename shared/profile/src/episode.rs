//! One episode of a run, from its messages' headers: each stage's span, the wait before each
//! stage, the critical path, the outcome, and what is missing or empty.

use std::collections::BTreeMap;

use msgs::{GraspSet, Header, Outcome, PoseBatch, SceneTask, Topic};
use record::{Message, Recording};

use crate::ProfileError;
use crate::path::{CriticalPath, Segment, Wait};
use crate::stage::{EXCHANGE, Span, Stage, ms, topic_index};

/// What the executor reported.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The object ended on the shelf as asked.
    pub success: bool,
    /// The failure's name (`episode::Failure::name`, or the executor's error); empty on success.
    pub failure: String,
    /// From the frame's capture to the first executable plan, ms; None without a plan.
    pub planning_ms: Option<f64>,
}

/// What a budget is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measure {
    /// From the capture to the executor's first executable plan (`outcome.planning_ms`).
    Planning,
    /// No plan was found: from the capture to the outcome that says so.
    NoPlan,
}

/// One episode's timing.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeProfile {
    /// The headers' episode id.
    pub episode: u64,
    /// When the camera captured the frame, ns.
    pub capture_ns: u64,
    /// Each stage's span by [`Stage::index`]; None for a stage that published nothing. The
    /// camera's runs from its first message's start (the capture) to its last one's end.
    pub spans: [Option<Span>; 5],
    /// The wait before each stage by [`Stage::index`] (None for the camera, and for a stage
    /// that did not run or whose inputs were not recorded).
    pub waits: [Option<Wait>; 5],
    /// The chain of stages and waits ending at the outcome (or at the last stage that ran).
    pub critical_path: CriticalPath,
    /// The outcome; None for an episode that never got one (interrupted, timed out).
    pub verdict: Option<Verdict>,
    /// Perception found no target, for this reason: grasp and sampler published empty messages.
    pub no_target: Option<String>,
    /// Topics the episode published without content (a grasp set or pose batch with nothing).
    pub empty: Vec<Topic>,
    /// Topics the episode has no message of.
    pub missing: Vec<Topic>,
    /// Anything else odd (duplicate messages, differing capture times, a stage that started
    /// before its input was published).
    pub notes: Vec<String>,
}

impl EpisodeProfile {
    /// The span of `stage`, if it ran.
    pub fn span(&self, stage: Stage) -> Option<Span> {
        self.spans[stage.index()]
    }

    /// The wait before `stage`, if it ran and its inputs were recorded.
    pub fn wait(&self, stage: Stage) -> Option<Wait> {
        self.waits[stage.index()]
    }

    /// Capture to the outcome's end, ns; None without an outcome.
    pub fn end_to_end_ns(&self) -> Option<u64> {
        self.span(Stage::Executor).map(|s| s.end_ns.saturating_sub(self.capture_ns))
    }

    /// The latency a planning budget is held to, ms: capture to plan, or capture to the
    /// outcome when there is no plan; None without an outcome.
    pub fn latency(&self) -> Option<(Measure, f64)> {
        let verdict = self.verdict.as_ref()?;
        match verdict.planning_ms {
            Some(planning) => Some((Measure::Planning, planning)),
            None => self.end_to_end_ns().map(|ns| (Measure::NoPlan, ms(ns))),
        }
    }

    /// The critical path up to the moment the budget is measured at (the plan, or the outcome).
    pub fn budget_path(&self) -> Vec<Segment> {
        match self.latency() {
            Some((_, latency)) => {
                self.critical_path.until(self.capture_ns.saturating_add((latency * 1e6).round() as u64))
            }
            None => Vec::new(),
        }
    }
}

/// The first message of each topic of one episode: header, index within its topic, message.
#[derive(Default)]
struct Gathered<'a> {
    first: [Option<(Header, usize, &'a Message)>; Topic::ALL.len()],
    duplicates: [usize; Topic::ALL.len()],
}

/// Every episode of `rec`, by episode id.
pub(crate) fn episodes(rec: &Recording) -> Result<Vec<EpisodeProfile>, ProfileError> {
    let mut by_episode: BTreeMap<u64, Gathered> = BTreeMap::new();
    let mut per_topic = [0usize; Topic::ALL.len()];
    for m in &rec.messages {
        let t = topic_index(m.topic);
        let index = per_topic[t];
        per_topic[t] += 1;
        let header = m.header().map_err(|source| decode_error(rec, m.topic, index, source))?;
        let g = by_episode.entry(header.episode).or_default();
        match g.first[t] {
            None => g.first[t] = Some((header, index, m)),
            Some(_) => g.duplicates[t] += 1,
        }
    }
    by_episode.into_iter().map(|(episode, g)| episode_of(rec, episode, &g)).collect()
}

fn episode_of(rec: &Recording, episode: u64, g: &Gathered) -> Result<EpisodeProfile, ProfileError> {
    let header = |topic: Topic| g.first[topic_index(topic)].map(|(h, _, _)| h);
    let mut notes = Vec::new();
    for topic in Topic::ALL.into_iter().filter(|t| !EXCHANGE.contains(t)) {
        let n = g.duplicates[topic_index(topic)];
        if n > 0 {
            notes.push(format!("{} more {} message(s); the first is used", n, topic.service_name()));
        }
    }
    let present: Vec<Header> = g.first.iter().flatten().map(|(h, _, _)| *h).collect();
    let capture_ns = header(Topic::RgbdFrame)
        .or_else(|| present.iter().min_by_key(|h| h.capture_ns).copied())
        .map_or(0, |h| h.capture_ns);
    // The scene truth goes out before the capture (the executor builds its simulated world
    // first), so it carries its own time.
    let captured: Vec<&Header> = present.iter().filter(|h| h.topic != Topic::SceneTruth as u32).collect();
    if captured.iter().any(|h| h.capture_ns != capture_ns) {
        notes.push("its messages carry different capture times; the frame's is used".into());
    }

    let mut spans = [None; 5];
    for stage in Stage::ALL {
        // The camera's span is the capture: prompt and frame, not the truth published before.
        let outs: Vec<Header> =
            stage.outputs().iter().filter(|&&t| t != Topic::SceneTruth).filter_map(|&t| header(t)).collect();
        if let (Some(start_ns), Some(end_ns)) =
            (outs.iter().map(|h| h.stage_start_ns).min(), outs.iter().map(|h| h.stage_end_ns).max())
        {
            spans[stage.index()] = Some(Span { start_ns, end_ns });
        }
    }
    let mut waits = [None; 5];
    for stage in &Stage::ALL[1..] {
        let (Some(span), Some((topic, input))) = (
            spans[stage.index()],
            stage.inputs().iter().filter_map(|&t| Some((t, header(t)?))).max_by_key(|(_, h)| h.stage_end_ns),
        ) else {
            continue;
        };
        if span.start_ns < input.stage_end_ns {
            notes.push(format!(
                "{stage} started {:.3} ms before its input {} was published",
                ms(input.stage_end_ns - span.start_ns),
                topic.service_name()
            ));
        }
        let from = Stage::of_topic(topic);
        let ns = span.start_ns.saturating_sub(input.stage_end_ns);
        waits[stage.index()] = Some(Wait { topic, from, input_end_ns: input.stage_end_ns, ns });
    }

    let body = |topic: Topic| g.first[topic_index(topic)].map(|(_, index, m)| (index, m));
    let verdict = match body(Topic::Outcome) {
        Some((index, m)) => {
            let o = msgs::from_bytes::<Outcome>(&m.data)
                .map_err(|source| decode_error(rec, Topic::Outcome, index, source))?;
            Some(Verdict {
                success: o.success != 0,
                failure: o.failure.lossy().into_owned(),
                planning_ms: Some(o.planning_ms).filter(|ms| ms.is_finite()),
            })
        }
        None => None,
    };
    let mut no_target = None;
    if let Some((index, m)) = body(Topic::SceneTask) {
        let t = msgs::from_bytes::<SceneTask>(&m.data)
            .map_err(|source| decode_error(rec, Topic::SceneTask, index, source))?;
        if t.target_class < 0 {
            no_target =
                Some(t.reason.lossy().into_owned()).filter(|r| !r.is_empty()).or(Some("no target".into()));
        }
    }
    let mut empty = Vec::new();
    if let Some((index, m)) = body(Topic::GraspSet) {
        let s = msgs::from_bytes::<GraspSet>(&m.data)
            .map_err(|source| decode_error(rec, Topic::GraspSet, index, source))?;
        if s.picks().is_empty() || s.places().is_empty() {
            empty.push(Topic::GraspSet);
        }
    }
    if let Some((index, m)) = body(Topic::PoseBatch) {
        let b = msgs::from_bytes::<PoseBatch>(&m.data)
            .map_err(|source| decode_error(rec, Topic::PoseBatch, index, source))?;
        if b.poses().is_empty() {
            empty.push(Topic::PoseBatch);
        }
    }
    // The robot's exchange with the world varies per episode (none in the oracle regime).
    let missing = Topic::ALL.into_iter().filter(|&t| !EXCHANGE.contains(&t) && header(t).is_none()).collect();
    Ok(EpisodeProfile {
        episode,
        capture_ns,
        critical_path: CriticalPath::walk(&spans, &waits),
        spans,
        waits,
        verdict,
        no_target,
        empty,
        missing,
        notes,
    })
}

fn decode_error(rec: &Recording, topic: Topic, index: usize, source: msgs::MsgError) -> ProfileError {
    ProfileError::Decode { path: rec.path.clone(), topic, index, source }
}
