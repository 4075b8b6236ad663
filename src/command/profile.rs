//! `reorient profile`: the latency profile of a recorded run (`profile::profile`) as tables:
//! stages, episodes with their critical paths, critical-path shares, budget violations, topics
//! and unusual episodes; with `--out DIR` also `trace.json` (Chrome trace events, for Perfetto),
//! `timeline.svg` / `.png` and `histogram.svg` / `.png`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use profile::{Distribution, EpisodeProfile, Measure, Profile, Stage};

use crate::cli::ProfileArgs;
use crate::command::print;

pub fn run(args: &ProfileArgs) -> anyhow::Result<()> {
    // Every error of reading and profiling names the file.
    let rec = record::read(&args.run)?;
    let budget_ms = profile::budget_ms(&rec, args.budget_ms)?;
    let p = profile::profile(&rec, budget_ms)?;
    let mut out = report(&p);
    if let Some(dir) = &args.out {
        let _ = writeln!(out, "\n{}", write_files(&p, dir)?);
    }
    print(&out)
}

/// Writes the trace and the charts into `dir`; says what it wrote.
fn write_files(p: &Profile, dir: &Path) -> anyhow::Result<String> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let trace = serde_json::to_vec(&profile::chrome_trace(p))?;
    let (timeline, histograms) = (profile::Timeline::of(p), profile::Histograms::of(p));
    let files = [
        ("trace.json", trace),
        ("timeline.svg", plot::svg(&timeline)?.into_bytes()),
        ("timeline.png", plot::png(&timeline)?),
        ("histogram.svg", plot::svg(&histograms)?.into_bytes()),
        ("histogram.png", plot::png(&histograms)?),
    ];
    let mut written = Vec::new();
    for (name, bytes) in files {
        let path = dir.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
        written.push(path.display().to_string());
    }
    Ok(format!("wrote {} (trace.json opens in https://ui.perfetto.dev)", written.join(", ")))
}

fn report(p: &Profile) -> String {
    let mut o = String::new();
    let with_outcome = p.episodes.iter().filter(|e| e.verdict.is_some()).count();
    let _ = writeln!(
        o,
        "run {}: planner {}, {} episodes ({with_outcome} with an outcome), {} messages over {:.1} s; budget {} ms{}",
        p.path.display(),
        p.planner.as_deref().unwrap_or("?"),
        p.episodes.len(),
        p.messages,
        p.duration_ns as f64 / 1e9,
        p.budget_ms,
        if p.truncated { "; TRUNCATED recording (its writer was killed)" } else { "" },
    );
    stages(&mut o, p);
    episodes(&mut o, p);
    critical(&mut o, p);
    violations(&mut o, p);
    topics(&mut o, p);
    unusual(&mut o, p);
    o
}

fn stages(o: &mut String, p: &Profile) {
    let _ = writeln!(o, "\n| stage | process | runs | mean | p50 | p90 | p99 | max | wait p50 | wait max |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    let row = |o: &mut String, name: &str, what: &str, d: Option<&Distribution>, w: Option<&Distribution>| {
        let (n, cols) = match d {
            Some(d) => (d.n, [d.mean, d.p50, d.p90, d.p99, d.max].map(ms).join(" | ")),
            None => (0, ["-"; 5].join(" | ")),
        };
        let waits = w.map_or("- | -".into(), |w| format!("{} | {}", ms(w.p50), ms(w.max)));
        let _ = writeln!(o, "| {name} | {what} | {n} | {cols} | {waits} |");
    };
    for s in &p.stages {
        row(o, s.stage.name(), s.stage.process(), s.duration.as_ref(), s.wait.as_ref());
    }
    row(o, "end to end", "capture -> outcome", p.end_to_end.as_ref(), None);
    row(o, "planning", "capture -> plan", p.planning.as_ref(), None);
}

fn verdict(e: &EpisodeProfile) -> String {
    match &e.verdict {
        None => "no outcome".into(),
        Some(v) if v.success => "success".into(),
        Some(v) if v.failure.is_empty() => "failed".into(),
        Some(v) => format!("failed ({})", v.failure),
    }
}

fn episodes(o: &mut String, p: &Profile) {
    let _ = writeln!(o, "\n| episode | outcome | planning | end to end | critical path |");
    let _ = writeln!(o, "|---|---|---|---|---|");
    for e in &p.episodes {
        let planning = match e.latency() {
            Some((Measure::Planning, l)) => {
                format!("{}{}", ms(l), if l > p.budget_ms { " OVER" } else { "" })
            }
            Some((Measure::NoPlan, _)) => "no plan".into(),
            None => "-".into(),
        };
        let e2e = e.end_to_end_ns().map_or("-".into(), |ns| ms(profile::ms(ns)));
        let mut path = e.critical_path.describe();
        if !e.critical_path.reaches_outcome && !path.is_empty() {
            path.push_str(" (no outcome)");
        }
        let _ = writeln!(o, "| {} | {} | {planning} | {e2e} | {path} |", e.episode, verdict(e));
    }
}

fn critical(o: &mut String, p: &Profile) {
    if p.critical.is_empty() {
        let _ = writeln!(o, "\nno episode reached an outcome: no critical path to summarise");
        return;
    }
    let _ = writeln!(o, "\n| critical path step | episodes | mean | share of end to end |");
    let _ = writeln!(o, "|---|---|---|---|");
    for s in &p.critical {
        let _ =
            writeln!(o, "| {} | {} | {} | {:.1}% |", s.step, s.episodes, ms(s.mean_ms), 100.0 * s.mean_share);
    }
}

fn violations(o: &mut String, p: &Profile) {
    let measured = p.measured();
    if p.violations.is_empty() {
        let _ = writeln!(o, "\nbudget: all {measured} measured episodes within {} ms", p.budget_ms);
        return;
    }
    let _ = writeln!(
        o,
        "\nbudget: {} of {measured} measured episodes over {} ms (blame: the step furthest over its share of the budget)",
        p.violations.len(),
        p.budget_ms
    );
    let _ = writeln!(o, "\n| episode | latency | over by | blame | its time | its share | longest step |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for v in &p.violations {
        let latency = match v.measure {
            Measure::Planning => ms(v.latency_ms),
            Measure::NoPlan => format!("{} (no plan)", ms(v.latency_ms)),
        };
        let (blame, time, share) = v.blame.map_or(("-".into(), "-".into(), "-".into()), |b| {
            (b.step.to_string(), ms(b.ms), ms(b.allowance_ms))
        });
        let longest = v.longest.map_or("-".into(), |l| format!("{} {}", l.step, ms(l.ms)));
        let _ = writeln!(
            o,
            "| {} | {latency} | {} | {blame} | {time} | {share} | {longest} |",
            v.episode,
            ms(v.over_ms)
        );
    }
}

fn topics(o: &mut String, p: &Profile) {
    let _ = writeln!(o, "\n| topic | messages | size | total | rate | bandwidth | to recorder p50 | max |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    for t in &p.topics {
        let rate = t.rate_hz.map_or("-".into(), |r| format!("{r:.2} Hz"));
        let bandwidth = t.bytes_per_s.map_or("-".into(), |b| format!("{}/s", bytes(b)));
        let delivery = t.delivery.map_or("- | -".into(), |d| format!("{} | {}", ms(d.p50), ms(d.max)));
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {rate} | {bandwidth} | {delivery} |",
            t.topic.service_name(),
            t.count,
            bytes(t.message_bytes as f64),
            bytes(t.total_bytes as f64)
        );
    }
}

/// Episodes without an outcome, missing a topic, without a target, with empty messages, or
/// with notes.
fn unusual(o: &mut String, p: &Profile) {
    let mut lines = Vec::new();
    for e in &p.episodes {
        let mut what = Vec::new();
        if e.verdict.is_none() {
            let last = Stage::ALL.into_iter().rev().find(|s| e.span(*s).is_some());
            what.push(format!("no outcome (last stage: {})", last.map_or("none", Stage::name)));
        }
        if !e.missing.is_empty() {
            let names: Vec<&str> = e.missing.iter().map(|t| t.service_name()).collect();
            what.push(format!("missing {}", names.join(", ")));
        }
        if let Some(reason) = &e.no_target {
            if reason.starts_with("no target") {
                what.push(format!("perception: {reason}"));
            } else {
                what.push(format!("perception found no target ({reason})"));
            }
        }
        if !e.empty.is_empty() {
            let names: Vec<&str> = e.empty.iter().map(|t| t.service_name()).collect();
            what.push(format!("empty {}", names.join(", ")));
        }
        what.extend(e.notes.iter().cloned());
        if !what.is_empty() {
            lines.push(format!("- episode {}: {}", e.episode, what.join("; ")));
        }
    }
    if !lines.is_empty() {
        let _ = writeln!(o, "\nepisodes to look at:\n{}", lines.join("\n"));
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

/// `72 B`, `1.4 MiB`.
fn bytes(b: f64) -> String {
    match b {
        b if b >= 1024.0 * 1024.0 => format!("{:.1} MiB", b / (1024.0 * 1024.0)),
        b if b >= 1024.0 => format!("{:.1} KiB", b / 1024.0),
        b => format!("{b:.0} B"),
    }
}
