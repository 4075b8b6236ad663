//! What the launcher sees of a run through its own subscribers: an account of every episode
//! (its stage times and outcome, or why it has none), what the graph published per topic, and
//! the recording held against that.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use graph::{Process, Subscriber};
use msgs::{
    Execution, GraspSet, Header, MotionPlan, Observation, Outcome, PoseBatch, RgbdFrame, SceneTask,
    SceneTruth, TaskPrompt, Topic,
};
use pipeline::clock::ms_between;
use profile::percentile;

/// Why watching a run failed.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    #[error(transparent)]
    Graph(#[from] graph::GraphError),
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error(transparent)]
    Message(#[from] msgs::MsgError),
    #[error(transparent)]
    Record(#[from] record::Error),
}

/// One episode as the launcher saw it.
#[derive(Clone, Debug, Default)]
pub struct EpisodeReport {
    pub episode: u64,
    pub scene_seed: u64,
    pub task_index: u32,
    pub seed: u64,
    pub stages: BTreeMap<&'static str, f64>,
    pub outcome: Option<Outcome>,
    /// Why it has no outcome.
    pub interrupted: Option<String>,
    /// An outcome that came after the episode was counted interrupted (camera-replay had
    /// moved on): kept for the summary, not counted.
    pub late_outcome: Option<Outcome>,
}

impl EpisodeReport {
    /// Takes `o` as the episode's account unless it has one already (an outcome, or an
    /// interruption, which camera-replay counted too): whether it was taken.
    pub fn account_outcome(&mut self, o: Outcome) -> bool {
        if self.outcome.is_some() || self.interrupted.is_some() {
            self.late_outcome.get_or_insert(o);
            return false;
        }
        self.outcome = Some(o);
        true
    }

    /// Counts the episode interrupted, `why` naming the process to blame, unless it has an
    /// account already: whether it was.
    pub fn account_interrupted(&mut self, why: &str) -> bool {
        if self.outcome.is_some() || self.interrupted.is_some() {
            return false;
        }
        self.interrupted = Some(format!("interrupted: {why}"));
        true
    }

    pub fn success(&self) -> bool {
        self.outcome.is_some_and(|o| o.success != 0)
    }

    /// Frame captured -> first executable motion plan, ms (None: no plan).
    pub fn planning_ms(&self) -> Option<f64> {
        self.outcome.map(|o| o.planning_ms).filter(|ms| ms.is_finite())
    }
}

/// What a launched run produced.
#[derive(Debug)]
pub struct RunReport {
    pub run: String,
    /// The host this launcher ran, in a graph across hosts.
    pub host: Option<String>,
    /// Whether the episodes were watched here (false on a host without the ending process).
    pub watches_episodes: bool,
    pub episodes: Vec<EpisodeReport>,
    pub record: Option<PathBuf>,
    pub failed: bool,
    pub restarts: Vec<String>,
    pub budget_ms: u64,
    /// The run's iceoryx2 files still present after shutdown (none, unless a node leaked).
    pub leftovers: Vec<PathBuf>,
    /// What the graph published per topic, as the launcher's own subscribers saw it.
    pub published: Published,
}

/// The launcher's own subscriber of every topic.
pub struct Watch {
    frames: Subscriber<RgbdFrame>,
    prompts: Subscriber<TaskPrompt>,
    truths: Subscriber<SceneTruth>,
    tasks: Subscriber<SceneTask>,
    grasps: Subscriber<GraspSet>,
    batches: Subscriber<PoseBatch>,
    outcomes: Subscriber<Outcome>,
    plans: Subscriber<MotionPlan>,
    executions: Subscriber<Execution>,
    observations: Subscriber<Observation>,
    /// When the robot began each episode's first request, ns: its stage runs from there to
    /// the outcome.
    acting_since: BTreeMap<u64, u64>,
    /// Messages seen per topic (`Topic::ALL` order): what the graph published, to hold the
    /// recording against.
    seen: Published,
}

/// Messages per topic in `Topic::ALL` order.
pub type Published = [u64; Topic::ALL.len()];

fn stage(h: &Header) -> f64 {
    ms_between(h.stage_start_ns, h.stage_end_ns)
}

impl Watch {
    /// What the graph published per topic, as seen so far.
    pub fn published(&self) -> Published {
        self.seen
    }

    pub fn new(p: &Process) -> Result<Watch, WatchError> {
        Ok(Watch {
            frames: p.subscriber(Topic::RgbdFrame)?,
            prompts: p.subscriber(Topic::TaskPrompt)?,
            truths: p.subscriber(Topic::SceneTruth)?,
            tasks: p.subscriber(Topic::SceneTask)?,
            grasps: p.subscriber(Topic::GraspSet)?,
            batches: p.subscriber(Topic::PoseBatch)?,
            outcomes: p.subscriber(Topic::Outcome)?,
            plans: p.subscriber(Topic::MotionPlan)?,
            executions: p.subscriber(Topic::Execution)?,
            observations: p.subscriber(Topic::Observation)?,
            acting_since: BTreeMap::new(),
            seen: [0; Topic::ALL.len()],
        })
    }

    /// Reads what arrived; returns the episodes that got their outcome.
    pub fn drain(&mut self, eps: &mut BTreeMap<u64, EpisodeReport>) -> Result<Vec<u64>, WatchError> {
        while let Some(f) = self.frames.receive()? {
            f.header.check(Topic::RgbdFrame)?;
            self.seen[Topic::RgbdFrame.index()] += 1;
        }
        while let Some(p) = self.prompts.receive()? {
            p.header.check(Topic::TaskPrompt)?;
            self.seen[Topic::TaskPrompt.index()] += 1;
        }
        while let Some(t) = self.truths.receive()? {
            t.header.check(Topic::SceneTruth)?;
            self.seen[Topic::SceneTruth.index()] += 1;
            eps.insert(
                t.header.episode,
                EpisodeReport {
                    episode: t.header.episode,
                    scene_seed: t.scene_seed,
                    task_index: t.task_index,
                    seed: t.header.seed,
                    ..Default::default()
                },
            );
        }
        while let Some(t) = self.tasks.receive()? {
            t.header.check(Topic::SceneTask)?;
            self.seen[Topic::SceneTask.index()] += 1;
            if let Some(e) = eps.get_mut(&t.header.episode) {
                e.stages.insert("perception", stage(&t.header));
            }
        }
        while let Some(g) = self.grasps.receive()? {
            g.header.check(Topic::GraspSet)?;
            self.seen[Topic::GraspSet.index()] += 1;
            if let Some(e) = eps.get_mut(&g.header.episode) {
                e.stages.insert("grasps", stage(&g.header));
            }
        }
        while let Some(b) = self.batches.receive()? {
            b.header.check(Topic::PoseBatch)?;
            self.seen[Topic::PoseBatch.index()] += 1;
            if let Some(e) = eps.get_mut(&b.header.episode) {
                e.stages.insert("sampling", stage(&b.header));
            }
        }
        while let Some(m) = self.plans.receive()? {
            m.header.check(Topic::MotionPlan)?;
            self.seen[Topic::MotionPlan.index()] += 1;
            self.acting_since.entry(m.header.episode).or_insert(m.header.stage_start_ns);
        }
        while let Some(x) = self.executions.receive()? {
            x.header.check(Topic::Execution)?;
            self.seen[Topic::Execution.index()] += 1;
        }
        while let Some(f) = self.observations.receive()? {
            f.header.check(Topic::Observation)?;
            self.seen[Topic::Observation.index()] += 1;
        }
        let mut done = Vec::new();
        while let Some(o) = self.outcomes.receive()? {
            o.header.check(Topic::Outcome)?;
            self.seen[Topic::Outcome.index()] += 1;
            if let Some(e) = eps.get_mut(&o.header.episode) {
                let executor = match self.acting_since.remove(&o.header.episode) {
                    Some(since) => ms_between(since, o.header.stage_end_ns),
                    None => stage(&o.header),
                };
                e.stages.insert("executor", executor);
                if e.account_outcome(*o) {
                    done.push(o.header.episode);
                }
            }
        }
        Ok(done)
    }
}

/// One finished (or interrupted) episode as the launcher prints it.
pub fn episode_line(e: &EpisodeReport, budget_ms: u64) -> String {
    let Some(o) = e.outcome else {
        return format!(
            "episode {:>3}  scene {} task {}  FAILED  {}",
            e.episode,
            e.scene_seed,
            e.task_index,
            e.interrupted.as_deref().unwrap_or("no outcome")
        );
    };
    let verdict = if o.success != 0 {
        "success".to_string()
    } else {
        let f = o.failure.as_str("failure").unwrap_or("?");
        format!("failed ({f})")
    };
    let planning = match e.planning_ms() {
        Some(ms) => format!("{ms:.0} ms{}", if ms <= budget_ms as f64 { "" } else { " OVER BUDGET" }),
        None => "no plan".into(),
    };
    let split: Vec<String> = e.stages.iter().map(|(k, v)| format!("{k} {v:.0}")).collect();
    format!(
        "episode {:>3}  scene {} task {} seed {}  {}{}  planning {}  ({} ms)  tried {}",
        e.episode,
        e.scene_seed,
        e.task_index,
        e.seed,
        verdict,
        match (o.needs_reorientation != 0, o.reorientations) {
            (false, _) => ", direct".to_string(),
            (true, 0 | 1) => ", needs reorientation".to_string(),
            (true, n) => format!(", needs reorientation (picked up again, {n} reorientations)"),
        },
        planning,
        split.join(", "),
        o.candidates_tried
    )
}

/// The run's summary table, the interrupted episodes and restarts, and what shared memory
/// it left behind.
pub fn summary(r: &RunReport) -> String {
    let mut out = String::new();
    let mut line = |l: String| {
        out += &l;
        out.push('\n');
    };
    let n = r.episodes.len();
    let ok = r.episodes.iter().filter(|e| e.success()).count();
    let mut planning: Vec<f64> = r.episodes.iter().filter_map(EpisodeReport::planning_ms).collect();
    planning.sort_by(f64::total_cmp);
    let within = planning.iter().filter(|&&ms| ms <= r.budget_ms as f64).count();
    let fmt = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.0} ms"));
    line(String::new());
    line(format!(
        "| run | episodes | success | planning p50 | planning p99 | within {} ms | interrupted | restarts |",
        r.budget_ms
    ));
    line("|---|---|---|---|---|---|---|---|".to_string());
    line(format!(
        "| {} | {n} | {ok} ({:.0}%) | {} | {} | {within}/{} | {} | {} |",
        r.run,
        100.0 * ok as f64 / n.max(1) as f64,
        fmt(percentile(&planning, 50.0)),
        fmt(percentile(&planning, 99.0)),
        planning.len(),
        r.episodes.iter().filter(|e| e.outcome.is_none()).count(),
        r.restarts.len()
    ));
    for e in r.episodes.iter().filter(|e| e.outcome.is_none()) {
        line(format!("  episode {}: {}", e.episode, e.interrupted.as_deref().unwrap_or("no outcome")));
    }
    for e in r.episodes.iter().filter(|e| e.interrupted.is_some()) {
        if let Some(o) = e.late_outcome {
            let verdict = if o.success != 0 { "success" } else { "failed" };
            line(format!(
                "  episode {}: an outcome ({verdict}) came after it was counted interrupted; not counted",
                e.episode
            ));
        }
    }
    for s in &r.restarts {
        line(format!("  restarted: {s}"));
    }
    match r.leftovers.as_slice() {
        [] => line(format!("shared memory: nothing of run {} left behind", r.run)),
        files => {
            let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            line(format!(
                "shared memory: {} files of run {} left behind: {}",
                files.len(),
                r.run,
                names.join(", ")
            ));
        }
    }
    out
}

/// The recording held against what the graph published, per topic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordingCheck {
    /// (topic, published, recorded) in `Topic::ALL` order.
    pub topics: Vec<(Topic, u64, u64)>,
}

impl RecordingCheck {
    /// Reads `path` (also a file whose recorder was killed) and counts its lossless messages.
    pub fn of(path: &Path, published: &Published) -> Result<RecordingCheck, WatchError> {
        let rec = record::read(path)?;
        let mut recorded = [0u64; Topic::ALL.len()];
        for m in &rec.messages {
            recorded[m.topic.index()] += 1;
        }
        let topics = Topic::ALL.iter().enumerate().map(|(i, &t)| (t, published[i], recorded[i])).collect();
        Ok(RecordingCheck { topics })
    }

    /// Messages published and not in the recording, over all topics.
    pub fn lost(&self) -> u64 {
        self.topics.iter().map(|&(_, published, recorded)| published.saturating_sub(recorded)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(success: bool) -> Outcome {
        let mut o = *msgs::zeroed::<Outcome>();
        o.success = u8::from(success);
        o
    }

    /// The world dies in episode 3, then the executor in episode 7: episode 3 is counted once,
    /// for the world, and the later restart counts only episode 7.
    #[test]
    fn an_episode_is_accounted_once_whatever_dies_later() {
        let mut eps: BTreeMap<u64, EpisodeReport> =
            (1..=3).map(|e| (e, EpisodeReport { episode: e, ..Default::default() })).collect();
        for e in [1, 2] {
            assert!(eps.get_mut(&e).is_some_and(|r| r.account_outcome(outcome(true))));
        }
        let open = |eps: &mut BTreeMap<u64, EpisodeReport>, who: &str| -> Vec<u64> {
            let why = format!("{who} died and was restarted");
            eps.values_mut().filter_map(|r| r.account_interrupted(&why).then_some(r.episode)).collect()
        };
        assert_eq!(open(&mut eps, "world"), [3]);
        for e in 4..=7 {
            eps.insert(e, EpisodeReport { episode: e, ..Default::default() });
            if e < 7 {
                assert!(eps.get_mut(&e).is_some_and(|r| r.account_outcome(outcome(false))));
            }
        }
        assert_eq!(open(&mut eps, "executor"), [7]);
        assert_eq!(eps[&3].interrupted.as_deref(), Some("interrupted: world died and was restarted"));
        // A late outcome for episode 3 changes nothing but is kept for the summary.
        assert!(!eps.get_mut(&3).is_some_and(|r| r.account_outcome(outcome(true))));
        assert!(eps[&3].outcome.is_none() && eps[&3].late_outcome.is_some());
        // Nor does a second outcome replace the first.
        assert!(!eps.get_mut(&1).is_some_and(|r| r.account_outcome(outcome(false))));
        assert!(eps[&1].success());
    }
}
