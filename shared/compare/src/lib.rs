//! Whether B (this commit's run) is slower or less successful than A (the baseline), stage by
//! stage, beyond noise: what `reorient compare A B` reports.
//!
//! A and B are two recorded runs, or two `reorient bench` or `reorient eval` outputs. For each
//! planner and stage the two latency distributions are set side by side (n, p50, p90, p99);
//! with per-episode values on both sides they are tested with the Mann-Whitney U test
//! (`profile::mann_whitney`: normal approximation, ties corrected, two-sided) and sized by
//! the ratio of medians, the Hodges-Lehmann shift and Cliff's delta. Success per planner comes
//! with 95% Wilson intervals, and the episodes whose outcome changed are listed: by episode id
//! for recordings of the same inputs (the same scene truths), by (planner, scene seed, task
//! index, episode seed) for eval rows. For recordings of the same inputs every message is
//! compared as `reorient replay --verify` does, timestamps and `Outcome.planning_ms` masked,
//! and the first difference is named down to its field (the `fields` module).
//!
//! With `--max-slowdown` and `--max-success-drop` it guards CI: a threshold crossed is named
//! on its own line and the command fails.

mod error;
mod fields;
mod load;

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use msgs::{SceneTruth, Topic};
use record::Recording;
use serde::Serialize;

pub use self::error::CompareError;
use self::error::Result;
pub use self::load::{EpisodeOutcome, Latency, Rate, Side, Source, Values, side};

/// The thresholds and the significance level of a comparison.
#[derive(Clone, Debug)]
pub struct Options {
    /// Percent: a stage whose median grew by more (significantly, and by over
    /// `min_slowdown_ms`) crosses it.
    pub max_slowdown: Option<f64>,
    pub min_slowdown_ms: f64,
    pub alpha: f64,
    /// Percentage points of success.
    pub max_success_drop: Option<f64>,
}

/// Reads A and B (recordings, bench outputs or eval outputs, both of one kind) and compares
/// them.
pub fn compare_paths(a: &Path, b: &Path, args: &Options) -> Result<Comparison> {
    check(args)?;
    let mut a = load::side(a)?;
    let mut b = load::side(b)?;
    if a.source != b.source {
        return Err(CompareError::Refused(format!(
            "{} is a {} and {} a {}: compare two recorded runs, two bench outputs or two eval outputs",
            a.path.display(),
            a.source.name(),
            b.path.display(),
            b.source.name()
        )));
    }
    pair_runs(&mut a, &mut b);
    compare(&a, &b, args)
}

impl Comparison {
    /// The thresholds crossed, each in a few words (none: the comparison passes).
    pub fn crossed_briefly(&self) -> &[String] {
        &self.crossed_briefly
    }
}

fn check(args: &Options) -> Result<()> {
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(CompareError::Refused(format!(
            "--alpha {}: expected a significance level between 0 and 1",
            args.alpha
        )));
    }
    for (flag, v) in [
        ("--max-slowdown", args.max_slowdown),
        ("--max-success-drop", args.max_success_drop),
        ("--min-slowdown-ms", Some(args.min_slowdown_ms)),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(CompareError::Refused(format!("{flag} {v}: expected a number >= 0")));
        }
    }
    Ok(())
}

/// Two recorded runs are one planner each: rows match across them even when the planners
/// differ (then named `A's / B's`).
fn pair_runs(a: &mut Side, b: &mut Side) {
    if a.source != Source::Run {
        return;
    }
    let (Some(ga), Some(gb)) =
        (a.success.first().map(|r| r.group.clone()), b.success.first().map(|r| r.group.clone()))
    else {
        return;
    };
    if ga == gb {
        return;
    }
    let label = format!("{ga} / {gb}");
    for side in [a, b] {
        side.latency.iter_mut().for_each(|l| l.group = label.clone());
        side.success.iter_mut().for_each(|r| r.group = label.clone());
    }
}

/// One side, as the report names it.
#[derive(Debug, Serialize)]
struct SideInfo {
    path: String,
    source: &'static str,
    planners: Vec<String>,
    episodes: usize,
    notes: Vec<String>,
}

/// n and nearest-rank percentiles, ms; None where the side did not give them.
#[derive(Clone, Copy, Debug, Serialize)]
struct Spread {
    n: Option<usize>,
    p50: Option<f64>,
    p90: Option<f64>,
    p99: Option<f64>,
}

/// One stage of one planner, A against B.
#[derive(Debug, Serialize)]
struct LatencyRow {
    planner: String,
    stage: String,
    a: Option<Spread>,
    b: Option<Spread>,
    /// B's p50 over A's.
    median_ratio: Option<f64>,
    /// Hodges-Lehmann: the median of B - A over all pairs, ms.
    shift_ms: Option<f64>,
    /// P(B > A) - P(B < A).
    cliffs_delta: Option<f64>,
    /// U of B (pairs with B's value above A's, ties one half).
    u: Option<f64>,
    z: Option<f64>,
    /// Two-sided Mann-Whitney p; None without per-episode values on both sides.
    p: Option<f64>,
    /// p < alpha.
    significant: bool,
    /// Crossed --max-slowdown.
    flagged: bool,
}

/// Successes of `n`, the rate and its 95% Wilson interval.
#[derive(Clone, Copy, Debug, Serialize)]
struct RateOut {
    successes: usize,
    n: usize,
    rate: f64,
    low: f64,
    high: f64,
}

#[derive(Debug, Serialize)]
struct SuccessRow {
    planner: String,
    a: Option<RateOut>,
    b: Option<RateOut>,
    /// B's rate minus A's, percentage points.
    change_pp: Option<f64>,
    /// Crossed --max-success-drop.
    flagged: bool,
}

/// An episode whose outcome differs.
#[derive(Debug, Serialize)]
struct Changed {
    episode: String,
    a: String,
    b: String,
}

/// Where two recordings' messages first differ on a topic.
#[derive(Clone, Debug, Serialize)]
struct Difference {
    topic: &'static str,
    /// Position among the topic's compared messages.
    index: usize,
    episode: u64,
    /// First differing byte; None when only one recording has a message there.
    offset: Option<usize>,
    /// The field holding that byte.
    field: Option<String>,
}

impl Difference {
    fn describe(&self) -> String {
        let at = format!("message {} (episode {})", self.index, self.episode);
        match (self.offset, &self.field) {
            (None, _) => format!("{at}: in one recording only"),
            (Some(o), Some(f)) => format!("{at}: field `{f}` (byte {o})"),
            (Some(o), None) => format!("{at}: byte {o}"),
        }
    }
}

#[derive(Debug, Serialize)]
struct TopicRow {
    topic: &'static str,
    messages_a: usize,
    messages_b: usize,
    differing: usize,
    first: Option<Difference>,
}

/// The messages of two recordings of the same inputs, compared.
#[derive(Debug, Serialize)]
struct Messages {
    /// Episodes compared: those with an outcome in both.
    episodes: Vec<u64>,
    /// Header sequence numbers masked too (some episodes were left out).
    sequence_masked: bool,
    topics: Vec<TopicRow>,
    /// The earliest difference: lowest episode, then pipeline order.
    first: Option<Difference>,
}

/// Whether two recordings ran the same inputs.
#[derive(Debug, Serialize)]
struct Inputs {
    same: bool,
    /// Why not, or what matched.
    detail: String,
}

#[derive(Debug, Serialize)]
struct Thresholds {
    max_slowdown_pct: Option<f64>,
    min_slowdown_ms: f64,
    alpha: f64,
    max_success_drop_pp: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Comparison {
    a: SideInfo,
    b: SideInfo,
    thresholds: Thresholds,
    latency: Vec<LatencyRow>,
    success: Vec<SuccessRow>,
    /// Recordings only.
    inputs: Option<Inputs>,
    /// Episodes matched on both sides; None where episodes are not matched.
    matched_episodes: Option<usize>,
    only_in_a: Vec<String>,
    only_in_b: Vec<String>,
    changed: Vec<Changed>,
    messages: Option<Messages>,
    /// What limits the comparison (e.g. samples too small to be significant at alpha).
    notes: Vec<String>,
    /// A line per threshold crossed.
    crossed: Vec<String>,
    /// The same, in a few words each.
    #[serde(skip)]
    crossed_briefly: Vec<String>,
}

fn info(s: &Side) -> SideInfo {
    SideInfo {
        path: s.file.display().to_string(),
        source: s.source.name(),
        planners: s.success.iter().map(|r| r.group.clone()).collect(),
        episodes: s.episodes,
        notes: s.notes.clone(),
    }
}

fn compare(a: &Side, b: &Side, args: &Options) -> Result<Comparison> {
    let latency = latency_rows(a, b, args);
    let success = success_rows(a, b, args);
    // Samples too small for any difference to be significant, by planner and sizes.
    let mut small: Vec<(String, usize, usize, Vec<String>)> = Vec::new();
    for r in latency.iter().filter(|r| r.p.is_some()) {
        let (Some(na), Some(nb)) = (r.a.and_then(|s| s.n), r.b.and_then(|s| s.n)) else { continue };
        if profile::smallest_p(na, nb) < args.alpha {
            continue;
        }
        match small.iter_mut().find(|(g, x, y, _)| *g == r.planner && (*x, *y) == (na, nb)) {
            Some((_, _, _, stages)) => stages.push(r.stage.clone()),
            None => small.push((r.planner.clone(), na, nb, vec![r.stage.clone()])),
        }
    }
    let notes: Vec<String> = small
        .into_iter()
        .map(|(g, na, nb, stages)| {
            format!(
                "{g} {}: with {na} and {nb} values the smallest p the test can give is {}, not below alpha {}: none can be significant",
                stages.join(", "),
                p_value(Some(profile::smallest_p(na, nb))),
                args.alpha
            )
        })
        .collect();
    let (mut crossed, mut crossed_briefly) = (Vec::new(), Vec::new());
    for r in latency.iter().filter(|r| r.flagged) {
        crossed_briefly.push(format!("slowdown of {} {} ({})", r.planner, r.stage, pct(r.median_ratio)));
        let (a50, b50) = (r.a.and_then(|s| s.p50).unwrap_or(0.0), r.b.and_then(|s| s.p50).unwrap_or(0.0));
        crossed.push(format!(
            "slowdown: {} {}: median {} -> {} ({}, over {}%), p {} < {}",
            r.planner,
            r.stage,
            ms(a50),
            ms(b50),
            pct(r.median_ratio),
            args.max_slowdown.unwrap_or(0.0),
            p_value(r.p),
            args.alpha
        ));
    }
    for r in success.iter().filter(|r| r.flagged) {
        let (Some(ra), Some(rb)) = (r.a, r.b) else { continue };
        crossed_briefly.push(format!(
            "success drop of {} ({:+.1} pp)",
            r.planner,
            r.change_pp.unwrap_or(0.0)
        ));
        crossed.push(format!(
            "success drop: {}: {} -> {} ({:+.1} pp, over {} pp)",
            r.planner,
            rate(&ra),
            rate(&rb),
            r.change_pp.unwrap_or(0.0),
            args.max_success_drop.unwrap_or(0.0)
        ));
    }

    let (mut inputs, mut messages) = (None, None);
    let matched = match (&a.recording, &b.recording) {
        (Some(ra), Some(rb)) => {
            let i = same_inputs(ra, rb)?;
            let same = i.same;
            inputs = Some(i);
            if same {
                messages = Some(compare_messages(ra, rb));
            }
            same
        }
        _ => a.source == Source::Eval && !a.outcomes.is_empty() && !b.outcomes.is_empty(),
    };
    let (mut only_in_a, mut only_in_b, mut changed, mut matched_episodes) = (vec![], vec![], vec![], None);
    if matched {
        let index =
            |s: &Side| s.outcomes.iter().map(|o| (o.id.clone(), o.clone())).collect::<HashMap<_, _>>();
        let (ia, ib) = (index(a), index(b));
        let mut n = 0;
        for o in &a.outcomes {
            match ib.get(&o.id) {
                None => only_in_a.push(o.id.clone()),
                Some(other) => {
                    n += 1;
                    if differs(o, other) {
                        changed.push(Changed { episode: o.id.clone(), a: o.describe(), b: other.describe() });
                    }
                }
            }
        }
        only_in_b = b.outcomes.iter().filter(|o| !ia.contains_key(&o.id)).map(|o| o.id.clone()).collect();
        matched_episodes = Some(n);
    }
    Ok(Comparison {
        a: info(a),
        b: info(b),
        thresholds: Thresholds {
            max_slowdown_pct: args.max_slowdown,
            min_slowdown_ms: args.min_slowdown_ms,
            alpha: args.alpha,
            max_success_drop_pp: args.max_success_drop,
        },
        latency,
        success,
        inputs,
        matched_episodes,
        only_in_a,
        only_in_b,
        changed,
        messages,
        notes,
        crossed,
        crossed_briefly,
    })
}

fn differs(a: &EpisodeOutcome, b: &EpisodeOutcome) -> bool {
    a.success != b.success || a.failure != b.failure
}

/// Every (planner, stage) of A in A's order, then those only B has.
fn latency_rows(a: &Side, b: &Side, args: &Options) -> Vec<LatencyRow> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for l in a.latency.iter().chain(&b.latency) {
        let key = (l.group.clone(), l.stage.clone());
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    fn find<'s>(s: &'s Side, (g, st): &(String, String)) -> Option<&'s load::Values> {
        s.latency.iter().find(|l| &l.group == g && &l.stage == st).map(|l| &l.values)
    }
    let spread = |v: &load::Values| {
        let (n, p50, p90, p99) = v.spread();
        Spread { n, p50, p90, p99 }
    };
    keys.into_iter()
        .map(|key| {
            let (va, vb) = (find(a, &key), find(b, &key));
            let (sa, sb) = (va.map(spread), vb.map(spread));
            let (a50, b50) = (sa.and_then(|s| s.p50), sb.and_then(|s| s.p50));
            let median_ratio = match (a50, b50) {
                (Some(x), Some(y)) if x > 0.0 => Some(y / x),
                _ => None,
            };
            let samples = (va.and_then(load::Values::samples), vb.and_then(load::Values::samples));
            let (test, shift_ms) = match samples {
                (Some(x), Some(y)) => (profile::mann_whitney(x, y), profile::hodges_lehmann(x, y)),
                _ => (None, None),
            };
            let significant = test.is_some_and(|t| t.p < args.alpha);
            let flagged = match (args.max_slowdown, median_ratio, test, a50, b50) {
                (Some(max), Some(ratio), Some(t), Some(x), Some(y)) => {
                    ratio > 1.0 + max / 100.0 && significant && t.z > 0.0 && y - x > args.min_slowdown_ms
                }
                _ => false,
            };
            LatencyRow {
                planner: key.0,
                stage: key.1,
                a: sa,
                b: sb,
                median_ratio,
                shift_ms,
                cliffs_delta: test.map(|t| t.delta),
                u: test.map(|t| t.u_b),
                z: test.map(|t| t.z),
                p: test.map(|t| t.p),
                significant,
                flagged,
            }
        })
        .collect()
}

fn success_rows(a: &Side, b: &Side, args: &Options) -> Vec<SuccessRow> {
    let mut groups: Vec<String> = Vec::new();
    for r in a.success.iter().chain(&b.success) {
        if !groups.contains(&r.group) {
            groups.push(r.group.clone());
        }
    }
    let of = |s: &Side, g: &str| {
        let r = s.success.iter().find(|r| r.group == g)?;
        let (low, high) = profile::wilson(r.successes, r.n, profile::Z_95)?;
        Some(RateOut { successes: r.successes, n: r.n, rate: r.successes as f64 / r.n as f64, low, high })
    };
    groups
        .into_iter()
        .map(|g| {
            let (ra, rb) = (of(a, &g), of(b, &g));
            let change_pp = match (ra, rb) {
                (Some(x), Some(y)) => Some(100.0 * (y.rate - x.rate)),
                _ => None,
            };
            let flagged =
                matches!((args.max_success_drop, change_pp), (Some(max), Some(c)) if -c > max + 1e-9);
            SuccessRow { planner: g, a: ra, b: rb, change_pp, flagged }
        })
        .collect()
}

/// Each episode's scene truth: (episode, scene seed, task index, episode seed).
fn truths(rec: &Recording) -> Result<Vec<(u64, u64, u32, u64)>> {
    let mut t: Vec<_> = rec
        .of::<SceneTruth>()?
        .iter()
        .map(|t| (t.header.episode, t.scene_seed, t.task_index, t.header.seed))
        .collect();
    t.sort_unstable();
    t.dedup();
    Ok(t)
}

/// Two recordings ran the same inputs when every episode both have carries the same scene
/// truth (scene seed, task index, episode seed), and they have one in common.
fn same_inputs(a: &Recording, b: &Recording) -> Result<Inputs> {
    let (ta, tb) = (truths(a)?, truths(b)?);
    let by_episode: HashMap<u64, (u64, u32, u64)> = tb.iter().map(|&(e, s, t, k)| (e, (s, t, k))).collect();
    let mut common = 0;
    for &(e, s, t, k) in &ta {
        let Some(&(s2, t2, k2)) = by_episode.get(&e) else { continue };
        if (s, t, k) != (s2, t2, k2) {
            let detail =
                format!("episode {e}: scene {s} task {t} seed {k} against scene {s2} task {t2} seed {k2}");
            return Ok(Inputs { same: false, detail });
        }
        common += 1;
    }
    if common == 0 {
        return Ok(Inputs { same: false, detail: "no episode's scene truth in both".into() });
    }
    Ok(Inputs { same: true, detail: format!("the same scene truths in the {common} episodes both have") })
}

/// Compares the episodes both recordings finished, every topic, as `reorient replay --verify`
/// does: header timestamps and `Outcome.planning_ms` masked, and the header sequence too when
/// some episodes are left out (a restarted publisher numbers from 0 again).
fn compare_messages(a: &Recording, b: &Recording) -> Messages {
    let fb = b.finished_episodes();
    let mut episodes: Vec<u64> = a.finished_episodes().into_iter().filter(|e| fb.contains(e)).collect();
    episodes.sort_unstable();
    episodes.dedup();
    let c = record::compare_episodes(a, b, &Topic::ALL, &episodes);
    let (partial, diffs, a, b) = (c.sequence_masked, c.differences, c.a, c.b);
    let difference = |d: &record::TopicDiff| {
        d.first.map(|f| Difference {
            topic: d.topic.service_name(),
            index: f.index,
            episode: f.episode,
            offset: f.offset,
            field: f.offset.and_then(|o| fields::field_at(d.topic, o)),
        })
    };
    let topics: Vec<TopicRow> = Topic::ALL
        .iter()
        .map(|&t| {
            let d = diffs.iter().find(|d| d.topic == t);
            TopicRow {
                topic: t.service_name(),
                messages_a: a.by_topic(t).count(),
                messages_b: b.by_topic(t).count(),
                differing: d.map_or(0, |d| d.differing),
                first: d.and_then(difference),
            }
        })
        .collect();
    let first = diffs
        .iter()
        .filter_map(|d| Some((d.first?.episode, d.topic.index(), d)))
        .min_by_key(|(e, o, _)| (*e, *o))
        .and_then(|(_, _, d)| difference(d));
    Messages { episodes, sequence_masked: partial, topics, first }
}

/// The comparison as tables and lines for people.
pub fn report(c: &Comparison) -> String {
    let mut o = String::new();
    for (name, s) in [("A", &c.a), ("B", &c.b)] {
        let _ = writeln!(
            o,
            "{name}: {} ({}, {} {}, {} episodes)",
            s.path,
            s.source,
            if s.planners.len() == 1 { "planner" } else { "planners" },
            s.planners.join(", "),
            s.episodes
        );
        for n in &s.notes {
            let _ = writeln!(o, "   {n}");
        }
    }
    latency_table(&mut o, c);
    success_table(&mut o, c);
    outcomes(&mut o, c);
    messages(&mut o, c);
    thresholds(&mut o, c);
    o
}

fn latency_table(o: &mut String, c: &Comparison) {
    let _ = writeln!(
        o,
        "\nLatency, A -> B: median ratio B / A; shift: Hodges-Lehmann, median of B - A over all pairs; \
         delta: Cliff's, P(B > A) - P(B < A); p: Mann-Whitney U, two-sided (alpha {})",
        c.thresholds.alpha
    );
    let _ = writeln!(
        o,
        "\n| planner | stage | n | p50 | p90 | p99 | median ratio | shift | delta | p | verdict |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &c.latency {
        let pair = |f: &dyn Fn(&Spread) -> String| {
            format!("{} -> {}", r.a.as_ref().map_or("-".into(), f), r.b.as_ref().map_or("-".into(), f))
        };
        let n = pair(&|s| s.n.map_or("-".into(), |n| n.to_string()));
        let p50 = pair(&|s| s.p50.map_or("-".into(), ms));
        let p90 = pair(&|s| s.p90.map_or("-".into(), ms));
        let p99 = pair(&|s| s.p99.map_or("-".into(), ms));
        let ratio = r.median_ratio.map_or("-".into(), |x| format!("{x:.2}x ({})", pct(Some(x))));
        let shift =
            r.shift_ms.map_or("-".into(), |x| format!("{}{}", if x >= 0.0 { "+" } else { "" }, ms(x)));
        let delta = r.cliffs_delta.map_or("-".into(), |d| format!("{d:+.2}"));
        let verdict = match (r.flagged, r.significant, r.z) {
            (true, _, _) => "SLOWER: threshold crossed",
            (false, true, Some(z)) if z > 0.0 => "slower",
            (false, true, Some(_)) => "faster",
            (_, _, None) => "not tested",
            _ => "",
        };
        let _ = writeln!(
            o,
            "| {} | {} | {n} | {p50} | {p90} | {p99} | {ratio} | {shift} | {delta} | {} | {verdict} |",
            r.planner,
            r.stage,
            p_value(r.p)
        );
    }
}

fn success_table(o: &mut String, c: &Comparison) {
    if !c.notes.is_empty() {
        let _ = writeln!(o);
    }
    for n in &c.notes {
        let _ = writeln!(o, "note: {n}");
    }
    let _ = writeln!(o, "\nSuccess, with 95% Wilson intervals:\n");
    let _ = writeln!(o, "| planner | A | B | change | verdict |");
    let _ = writeln!(o, "|---|---|---|---|---|");
    for r in &c.success {
        let side = |x: &Option<RateOut>| x.as_ref().map_or("-".into(), rate);
        let change = r.change_pp.map_or("-".into(), |x| format!("{x:+.1} pp"));
        let flag = if r.flagged { "LOWER: threshold crossed" } else { "" };
        let _ = writeln!(o, "| {} | {} | {} | {change} | {flag} |", r.planner, side(&r.a), side(&r.b));
    }
}

fn outcomes(o: &mut String, c: &Comparison) {
    if let Some(i) = &c.inputs {
        let _ = writeln!(o, "\nInputs: {}{}", if i.same { "" } else { "not the same: " }, i.detail);
    }
    let Some(n) = c.matched_episodes else {
        let why = match c.inputs {
            Some(_) => "recordings of other inputs",
            None => "no per-episode outcomes",
        };
        let _ = writeln!(o, "\nEpisodes not matched ({why}).");
        return;
    };
    let by =
        if c.inputs.is_some() { "episode id" } else { "planner, scene seed, task index and episode seed" };
    let _ = writeln!(o, "\nOutcomes, matched by {by}: {} of {n} matched episodes changed", c.changed.len());
    if !c.changed.is_empty() {
        let _ = writeln!(o, "\n| episode | A | B |");
        let _ = writeln!(o, "|---|---|---|");
        for ch in &c.changed {
            let _ = writeln!(o, "| {} | {} | {} |", ch.episode, ch.a, ch.b);
        }
    }
    for (name, only) in [("A", &c.only_in_a), ("B", &c.only_in_b)] {
        if !only.is_empty() {
            let _ = writeln!(o, "only in {name} ({}): {}", only.len(), only.join(", "));
        }
    }
}

fn messages(o: &mut String, c: &Comparison) {
    let Some(m) = &c.messages else { return };
    let masked = if m.sequence_masked { ", header sequence" } else { "" };
    let _ = writeln!(
        o,
        "\nMessages of the {} episodes both finished (header timestamps{masked} and outcome.planning_ms masked):\n",
        m.episodes.len()
    );
    let _ = writeln!(o, "| topic | messages | differing | first difference |");
    let _ = writeln!(o, "|---|---|---|---|");
    for t in &m.topics {
        let first = t.first.as_ref().map_or("-".into(), Difference::describe);
        let _ =
            writeln!(o, "| {} | {} -> {} | {} | {first} |", t.topic, t.messages_a, t.messages_b, t.differing);
    }
    match &m.first {
        None => {
            let _ = writeln!(o, "every message identical");
        }
        Some(d) => {
            let _ = writeln!(o, "first message that differs: {} {}", d.topic, d.describe());
        }
    }
}

fn thresholds(o: &mut String, c: &Comparison) {
    let t = &c.thresholds;
    let mut set = Vec::new();
    if let Some(x) = t.max_slowdown_pct {
        set.push(format!(
            "a stage's median over {x}% and {} slower at p < {}",
            ms(t.min_slowdown_ms),
            t.alpha
        ));
    }
    if let Some(x) = t.max_success_drop_pp {
        set.push(format!("success lower by over {x} pp"));
    }
    if set.is_empty() {
        let _ = writeln!(o, "\nno thresholds set (--max-slowdown, --max-success-drop)");
        return;
    }
    let _ = writeln!(o, "\nthresholds: {}: {} crossed", set.join("; "), c.crossed.len());
    for line in &c.crossed {
        let _ = writeln!(o, "CROSSED {line}");
    }
}

/// `12/16 75% (51-90%)`.
fn rate(r: &RateOut) -> String {
    format!("{}/{} {:.0}% ({:.0}-{:.0}%)", r.successes, r.n, 100.0 * r.rate, 100.0 * r.low, 100.0 * r.high)
}

/// `+12%` from a ratio.
fn pct(ratio: Option<f64>) -> String {
    ratio.map_or("-".into(), |x| format!("{:+.0}%", 100.0 * (x - 1.0)))
}

fn p_value(p: Option<f64>) -> String {
    match p {
        None => "-".into(),
        Some(p) if p < 0.0001 => "<0.0001".into(),
        Some(p) if p < 0.01 => format!("{p:.4}"),
        Some(p) => format!("{p:.3}"),
    }
}

/// `812 ms`, `45.3 ms`, `0.82 ms`.
fn ms(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0} ms")
    } else if v.abs() >= 10.0 {
        format!("{v:.1} ms")
    } else {
        format!("{v:.2} ms")
    }
}
