//! The profile of a whole run: episodes, per-stage distributions, critical-path shares,
//! budget violations and topics.

use std::path::PathBuf;

use record::{Kind, Recording};

use crate::ProfileError;
use crate::budget::{Violation, checked, violations};
use crate::episode::{EpisodeProfile, Measure, episodes};
use crate::path::Step;
use crate::stage::{Stage, ms};
use crate::stats::Distribution;
use crate::topics::{TopicStats, topics};

/// One stage over the run's episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct StageStats {
    /// The stage.
    pub stage: Stage,
    /// Its span (start to end), ms, over the episodes in which it ran.
    pub duration: Option<Distribution>,
    /// The wait before it (its last input's publishing to its start), ms.
    pub wait: Option<Distribution>,
}

/// One step's part in the critical paths of the episodes that reached an outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct StepShare {
    /// The step.
    pub step: Step,
    /// On how many of those episodes' paths it lies.
    pub episodes: usize,
    /// Its mean time on them, ms.
    pub mean_ms: f64,
    /// Its mean share of their end-to-end latency, 0..=1.
    pub mean_share: f64,
}

/// The latency profile of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// The recording.
    pub path: PathBuf,
    /// The run's `planner` metadata, if any.
    pub planner: Option<String>,
    /// The budget the episodes are held to, ms.
    pub budget_ms: f64,
    /// The recording's writer was killed: what follows covers its complete chunks.
    pub truncated: bool,
    /// The earliest time in any header, ns: time 0 of the trace and the charts.
    pub origin_ns: u64,
    /// First to last receive time of the recording, ns.
    pub duration_ns: u64,
    /// Messages in the recording.
    pub messages: usize,
    /// Every episode, by id, complete or not.
    pub episodes: Vec<EpisodeProfile>,
    /// Each stage, in pipeline order.
    pub stages: Vec<StageStats>,
    /// Capture to outcome, ms, over the episodes with an outcome.
    pub end_to_end: Option<Distribution>,
    /// Capture to executable plan (`outcome.planning_ms`), over the episodes with a plan.
    pub planning: Option<Distribution>,
    /// The steps of the critical paths, in pipeline order.
    pub critical: Vec<StepShare>,
    /// Episodes over the budget, with the step to blame.
    pub violations: Vec<Violation>,
    /// Every topic, in pipeline order.
    pub topics: Vec<TopicStats>,
}

impl Profile {
    /// The statistics of `stage`.
    pub fn stage(&self, stage: Stage) -> &StageStats {
        &self.stages[stage.index()]
    }

    /// Episodes measured against the budget (those with an outcome).
    pub fn measured(&self) -> usize {
        self.episodes.iter().filter(|e| e.latency().is_some()).count()
    }

    /// Episodes without an outcome or missing any topic.
    pub fn incomplete(&self) -> impl Iterator<Item = &EpisodeProfile> {
        self.episodes.iter().filter(|e| e.verdict.is_none() || !e.missing.is_empty())
    }
}

/// The profile of the run `rec` against a planning budget of `budget_ms` (see
/// [`crate::budget_ms`] for the usual choice).
///
/// Errors: `rec` is not a run, or holds no messages; an outcome, scene task, grasp set or pose
/// batch does not decode; the budget is not a positive number.
pub fn profile(rec: &Recording, budget_ms: f64) -> Result<Profile, ProfileError> {
    if rec.kind != Kind::Run {
        return Err(ProfileError::NotARun { path: rec.path.clone(), kind: rec.kind });
    }
    if rec.messages.is_empty() {
        return Err(ProfileError::Empty { path: rec.path.clone() });
    }
    let budget_ms = checked(budget_ms)?;
    let episodes = episodes(rec)?;
    let (topics, duration_ns) = topics(rec);
    let origin_ns = episodes
        .iter()
        .flat_map(|e| e.spans.iter().flatten().map(|s| s.start_ns).chain([e.capture_ns]))
        .min()
        .unwrap_or(0);
    let stages = Stage::ALL
        .into_iter()
        .map(|stage| {
            let durations: Vec<f64> = episodes.iter().filter_map(|e| e.span(stage)).map(|s| s.ms()).collect();
            let waits: Vec<f64> = episodes.iter().filter_map(|e| e.wait(stage)).map(|w| ms(w.ns)).collect();
            StageStats { stage, duration: Distribution::of(&durations), wait: Distribution::of(&waits) }
        })
        .collect();
    let end_to_end: Vec<f64> = episodes.iter().filter_map(|e| e.end_to_end_ns()).map(ms).collect();
    let planning: Vec<f64> = episodes
        .iter()
        .filter_map(|e| e.latency())
        .filter(|(measure, _)| *measure == Measure::Planning)
        .map(|(_, ms)| ms)
        .collect();
    Ok(Profile {
        path: rec.path.clone(),
        planner: rec.metadata.get("planner").cloned(),
        budget_ms,
        truncated: rec.truncated,
        origin_ns,
        duration_ns,
        messages: rec.messages.len(),
        critical: critical_shares(&episodes),
        violations: violations(&episodes, budget_ms),
        stages,
        end_to_end: Distribution::of(&end_to_end),
        planning: Distribution::of(&planning),
        episodes,
        topics,
    })
}

/// Pipeline order of a step: the wait before a stage, then the stage.
fn order(step: &Step) -> usize {
    match step {
        Step::Wait { to, .. } => 2 * to.index(),
        Step::Stage(s) => 2 * s.index() + 1,
    }
}

fn critical_shares(episodes: &[EpisodeProfile]) -> Vec<StepShare> {
    let mut shares: Vec<StepShare> = Vec::new();
    for e in episodes.iter().filter(|e| e.critical_path.reaches_outcome) {
        let path = &e.critical_path;
        for s in &path.segments {
            let i = match shares.iter().position(|x| x.step == s.step) {
                Some(i) => i,
                None => {
                    shares.push(StepShare { step: s.step, episodes: 0, mean_ms: 0.0, mean_share: 0.0 });
                    shares.len() - 1
                }
            };
            let x = &mut shares[i];
            x.episodes += 1;
            x.mean_ms += ms(s.span.dur_ns());
            x.mean_share += path.share(s);
        }
    }
    for x in &mut shares {
        x.mean_ms /= x.episodes as f64;
        x.mean_share /= x.episodes as f64;
    }
    shares.sort_by_key(|x| (order(&x.step), x.step));
    shares
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use msgs::{Header, Topic};
    use record::Kind;

    use super::*;
    use crate::testing::{Episode, episode, write};

    const S: u64 = 1_000_000_000;

    /// Six episodes: four ordinary ones with varied times, one whose perception found no target,
    /// one interrupted after the grasps (no poses, no outcome), one without a plan.
    fn episodes() -> Vec<Episode> {
        let mut out = Vec::new();
        for i in 0..4u64 {
            let f = i as f64;
            out.push(episode(
                i + 1,
                100 * S + i * 3 * S + 1234 * i,
                [0.8 + 0.1 * f, 120.0 + 7.5 * f, 30.0 - 2.0 * f, 60.0 + 11.0 * f * f, 400.0 + 13.0 * f],
                [0.0, 0.3 + 0.05 * f, 0.2, 0.4 * f, 1.1],
            ));
        }
        let mut no_target = episode(5, 120 * S, [1.0, 90.0, 0.1, 0.2, 3.0], [0.0, 0.3, 0.2, 0.2, 0.5]);
        no_target.no_target = true;
        no_target.planning_ms = f64::NAN;
        no_target.success = false;
        out.push(no_target);
        let mut interrupted = episode(6, 125 * S, [1.0, 100.0, 25.0, 70.0, 380.0], [0.0; 5]);
        interrupted.stages[3] = None;
        interrupted.stages[4] = None;
        out.push(interrupted);
        out
    }

    fn run(dir: &tempfile::TempDir, episodes: &[Episode]) -> Recording {
        let path = dir.path().join("run.mcap");
        write(&path, Kind::Run, episodes);
        record::read(&path).expect("read the run")
    }

    #[test]
    fn latencies_match_the_raw_headers() {
        // The invariant: every number the profile gives is a difference of header times,
        // recomputed here from the raw bytes of each message.
        let dir = tempfile::tempdir().unwrap();
        let rec = run(&dir, &episodes());
        let p = profile(&rec, 1000.0).expect("profile");
        let mut raw: BTreeMap<(u64, u32), Header> = BTreeMap::new();
        for m in &rec.messages {
            let h = msgs::header_of(&m.data).unwrap();
            raw.insert((h.episode, h.topic), h);
        }
        let h = |e: u64, t: Topic| raw.get(&(e, t as u32)).copied();
        let ms = |ns: u64| ns as f64 / 1e6;
        assert_eq!(p.episodes.len(), 6);
        let mut perception = Vec::new();
        for e in &p.episodes {
            let n = e.episode;
            let frame = h(n, Topic::RgbdFrame).unwrap();
            assert_eq!(e.capture_ns, frame.capture_ns);
            // The capture: prompt and frame (the truth goes out before it).
            let camera: Vec<Header> =
                [Topic::TaskPrompt, Topic::RgbdFrame].iter().map(|&t| h(n, t).unwrap()).collect();
            let camera_ms = ms(camera.iter().map(|h| h.stage_end_ns).max().unwrap()
                - camera.iter().map(|h| h.stage_start_ns).min().unwrap());
            assert_eq!(e.span(Stage::Camera).unwrap().ms(), camera_ms);
            let task = h(n, Topic::SceneTask).unwrap();
            let prompt = h(n, Topic::TaskPrompt).unwrap();
            assert_eq!(e.span(Stage::Perception).unwrap().ms(), ms(task.stage_end_ns - task.stage_start_ns));
            perception.push(ms(task.stage_end_ns - task.stage_start_ns));
            let wait = e.wait(Stage::Perception).unwrap();
            assert_eq!(wait.ns, task.stage_start_ns - frame.stage_end_ns.max(prompt.stage_end_ns));
            assert_eq!(wait.topic, Topic::RgbdFrame);
            let grasps = h(n, Topic::GraspSet).unwrap();
            assert_eq!(e.wait(Stage::Grasp).unwrap().ns, grasps.stage_start_ns - task.stage_end_ns);
            match (h(n, Topic::PoseBatch), h(n, Topic::Outcome)) {
                (Some(batch), Some(outcome)) => {
                    let last_input = [Topic::SceneTruth, Topic::SceneTask, Topic::GraspSet, Topic::PoseBatch]
                        .iter()
                        .map(|&t| h(n, t).unwrap().stage_end_ns)
                        .max()
                        .unwrap();
                    assert_eq!(e.wait(Stage::Executor).unwrap().ns, outcome.stage_start_ns - last_input);
                    assert_eq!(
                        e.wait(Stage::Sampler).unwrap().ns,
                        batch.stage_start_ns - grasps.stage_end_ns
                    );
                    let e2e = outcome.stage_end_ns - frame.capture_ns;
                    assert_eq!(e.end_to_end_ns(), Some(e2e));
                    // The critical path tiles capture to outcome.
                    let path = &e.critical_path;
                    assert!(path.reaches_outcome && path.from_capture, "episode {n}");
                    assert_eq!(path.segments.iter().map(|s| s.span.dur_ns()).sum::<u64>(), e2e);
                    assert!((path.segments.iter().map(|s| path.share(s)).sum::<f64>() - 1.0).abs() < 1e-9);
                    let stages: Vec<Step> = path
                        .segments
                        .iter()
                        .map(|s| s.step)
                        .filter(|s| matches!(s, Step::Stage(_)))
                        .collect();
                    assert_eq!(stages, Stage::ALL.map(Step::Stage));
                }
                (batch, outcome) => {
                    assert_eq!((n, batch, outcome), (6, None, None));
                    assert_eq!(e.end_to_end_ns(), None);
                    assert!(!e.critical_path.reaches_outcome);
                    let last = e.critical_path.segments.last().unwrap();
                    assert_eq!(last.step, Step::Stage(Stage::Grasp));
                }
            }
        }
        // And against the times the episodes were made with.
        let made = episodes();
        for (e, m) in p.episodes.iter().zip(&made) {
            for stage in Stage::ALL {
                let want = m.stages[stage.index()].map(|(a, b)| b - a);
                assert_eq!(e.span(stage).map(|s| s.dur_ns()), want, "episode {} {stage}", e.episode);
            }
        }
        // Distributions over episodes: nearest rank of the values above.
        perception.sort_by(f64::total_cmp);
        let d = p.stage(Stage::Perception).duration.unwrap();
        assert_eq!((d.n, d.min, d.max), (6, perception[0], perception[5]));
        assert_eq!(d.p50, perception[2]);
        assert!((d.mean - perception.iter().sum::<f64>() / 6.0).abs() < 1e-9);
        assert_eq!(p.stage(Stage::Executor).duration.unwrap().n, 5);
        assert_eq!(p.end_to_end.unwrap().n, 5);
        assert_eq!(p.planning.unwrap().n, 4);
        assert_eq!(p.planning.unwrap().max, made[3].planning_ms);
        assert_eq!(p.planner.as_deref(), Some("reorientdiff"));
    }

    #[test]
    fn incomplete_and_empty_episodes_are_reported() {
        let dir = tempfile::tempdir().unwrap();
        let p = profile(&run(&dir, &episodes()), 1000.0).unwrap();
        let no_target = &p.episodes[4];
        assert_eq!(no_target.no_target.as_deref(), Some("the prompt names no known object"));
        assert_eq!(no_target.empty, [Topic::GraspSet, Topic::PoseBatch]);
        assert_eq!(no_target.verdict.as_ref().map(|v| (v.success, v.planning_ms)), Some((false, None)));
        assert_eq!(no_target.latency().map(|(m, _)| m), Some(Measure::NoPlan));
        let incomplete: Vec<u64> = p.incomplete().map(|e| e.episode).collect();
        assert_eq!(incomplete, [6]);
        assert_eq!(p.episodes[5].missing, [Topic::PoseBatch, Topic::Outcome]);
        assert_eq!(p.measured(), 5);
        assert!(
            p.episodes[..4].iter().all(|e| e.missing.is_empty() && e.empty.is_empty() && e.notes.is_empty())
        );
    }

    #[test]
    fn topics_count_bytes_and_rates() {
        let dir = tempfile::tempdir().unwrap();
        let rec = run(&dir, &episodes());
        let p = profile(&rec, 1000.0).unwrap();
        let first = rec.messages.iter().map(|m| m.log_time_ns).min().unwrap();
        let last = rec.messages.iter().map(|m| m.log_time_ns).max().unwrap();
        assert_eq!(p.duration_ns, last - first);
        for t in &p.topics {
            let n = rec.by_topic(t.topic).count();
            if crate::stage::EXCHANGE.contains(&t.topic) {
                // These episodes are of the oracle regime: no exchange with a world process.
                assert_eq!((t.count, n, t.rate_hz), (0, 0, Some(0.0)), "{:?}", t.topic);
                continue;
            }
            let want = match t.topic {
                Topic::PoseBatch | Topic::Outcome => 5,
                _ => 6,
            };
            assert_eq!((t.count, n), (want, want), "{:?}", t.topic);
            assert_eq!(t.total_bytes, (n * msgs::size_of_topic(t.topic)) as u64);
            let rate = t.rate_hz.unwrap();
            assert!((rate - n as f64 / ((last - first) as f64 / 1e9)).abs() < 1e-9);
            let delivery = t.delivery.unwrap();
            assert!((delivery.min - 0.05).abs() < 1e-9 && (delivery.max - 0.05).abs() < 1e-9);
        }
    }

    #[test]
    fn the_step_furthest_over_its_share_is_blamed() {
        // Four alike episodes under a 700 ms budget, then one whose sampler takes 400 ms more
        // while its executor (the longest step everywhere) is as usual.
        let dir = tempfile::tempdir().unwrap();
        let work = [1.0, 120.0, 30.0, 60.0, 500.0];
        let mut eps: Vec<Episode> =
            (0..4).map(|i| episode(i + 1, (10 + i) * S, work, [0.0, 0.5, 0.5, 0.5, 0.5])).collect();
        eps.push(episode(5, 20 * S, [1.0, 120.0, 30.0, 460.0, 500.0], [0.0, 0.5, 0.5, 0.5, 0.5]));
        let p = profile(&run(&dir, &eps), 700.0).unwrap();
        assert_eq!(p.violations.len(), 1, "{:?}", p.violations);
        let v = &p.violations[0];
        assert_eq!((v.episode, v.measure), (5, Measure::Planning));
        assert!((v.latency_ms - eps[4].planning_ms).abs() < 1e-9);
        assert!((v.over_ms - (v.latency_ms - 700.0)).abs() < 1e-9);
        let blame = v.blame.unwrap();
        assert_eq!(blame.step, Step::Stage(Stage::Sampler));
        assert!((blame.ms - 460.0).abs() < 1e-9);
        // The sampler's median share: 60 of (1 + 0.5 + 120 + 0.5 + 30 + 0.5 + 60 + 0.5 + 200) ms,
        // the executor counted up to its plan (40% of 500 ms).
        let total = 1.0 + 120.0 + 30.0 + 60.0 + 200.0 + 4.0 * 0.5;
        assert!((blame.allowance_ms - 700.0 * 60.0 / total).abs() < 1e-6, "{blame:?}");
        assert_eq!(v.longest.unwrap().step, Step::Stage(Stage::Sampler));
        // The critical-path summary covers all five episodes.
        let exec = p.critical.iter().find(|s| s.step == Step::Stage(Stage::Executor)).unwrap();
        assert_eq!(exec.episodes, 5);
        assert!((exec.mean_ms - 500.0).abs() < 1e-9);
        assert_eq!(p.critical.first().map(|s| s.step), Some(Step::Stage(Stage::Camera)));
        assert_eq!(p.critical.last().map(|s| s.step), Some(Step::Stage(Stage::Executor)));
    }

    #[test]
    fn a_scene_set_or_an_empty_run_is_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scenes.mcap");
        write(&path, Kind::SceneSet, &episodes()[..1]);
        let rec = record::read(&path).unwrap();
        let err = profile(&rec, 1000.0).expect_err("a scene set").to_string();
        assert!(
            err.contains("scenes.mcap") && err.contains("scene_set") && err.contains("not a run"),
            "{err}"
        );
        let empty = dir.path().join("empty.mcap");
        write(&empty, Kind::Run, &[]);
        let err = profile(&record::read(&empty).unwrap(), 1000.0).expect_err("empty").to_string();
        assert!(err.contains("empty.mcap") && err.contains("no messages"), "{err}");
    }

    #[test]
    fn the_budget_comes_from_the_caller_the_metadata_or_the_default() {
        let dir = tempfile::tempdir().unwrap();
        let mut rec = run(&dir, &episodes()[..1]);
        assert_eq!(crate::budget_ms(&rec, None).unwrap(), crate::DEFAULT_BUDGET_MS);
        assert_eq!(crate::budget_ms(&rec, Some(250.0)).unwrap(), 250.0);
        rec.metadata.insert("budget_ms".into(), "800".into());
        assert_eq!(crate::budget_ms(&rec, None).unwrap(), 800.0);
        assert_eq!(crate::budget_ms(&rec, Some(5.0)).unwrap(), 5.0);
        for bad in [0.0, -3.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(crate::budget_ms(&rec, Some(bad)), Err(ProfileError::Budget { .. })), "{bad}");
            assert!(profile(&rec, bad).is_err());
        }
        rec.metadata.insert("budget_ms".into(), "soon".into());
        let err = crate::budget_ms(&rec, None).expect_err("bad metadata").to_string();
        assert!(err.contains("run.mcap") && err.contains("\"soon\""), "{err}");
    }
}
