//! The run as Chrome trace events (the JSON Perfetto and `chrome://tracing` open).
//!
//! One track per process: process id `stage.index() + 1`, named after the process by `M`
//! (metadata) events, with a single thread of the same id named after the stage. Each stage of
//! each episode is an `X` (complete) event named after the stage, `ts` and `dur` in µs from the
//! profile's origin, its `args` holding the episode, the wait before it and whether it lies on
//! the episode's critical path. Inside the executor's event a nested `plan` event ends where
//! the executable plan was ready.

use serde_json::{Value, json};

use crate::Profile;
use crate::path::Step;
use crate::stage::{Stage, ms};

/// The profile as a trace: `{"traceEvents": [...], "displayTimeUnit": "ms", "otherData": {...}}`.
pub fn chrome_trace(p: &Profile) -> Value {
    let us = |ns: u64| ns.saturating_sub(p.origin_ns) as f64 / 1e3;
    let mut events = Vec::new();
    for stage in Stage::ALL {
        let id = stage.index() + 1;
        let meta = |name: &str, args: Value| json!({"name": name, "ph": "M", "ts": 0, "pid": id, "tid": id, "args": args});
        events.push(meta("process_name", json!({"name": stage.process()})));
        events.push(meta("process_sort_index", json!({"sort_index": id})));
        events.push(meta("thread_name", json!({"name": stage.name()})));
    }
    for e in &p.episodes {
        for stage in Stage::ALL {
            let Some(span) = e.span(stage) else { continue };
            let id = stage.index() + 1;
            let critical = e.critical_path.segments.iter().any(|s| s.step == Step::Stage(stage));
            let mut args = json!({"episode": e.episode, "critical": critical, "topics": stage.outputs().iter().map(|t| t.service_name()).collect::<Vec<_>>()});
            if let Some(w) = e.wait(stage) {
                args["wait_ms"] = json!(ms(w.ns));
                args["last_input"] = json!(w.topic.service_name());
            }
            if stage == Stage::Executor
                && let Some(v) = &e.verdict
            {
                args["success"] = json!(v.success);
                args["failure"] = json!(v.failure);
                args["planning_ms"] = json!(v.planning_ms);
            }
            if stage == Stage::Perception && e.no_target.is_some() {
                args["no_target"] = json!(e.no_target);
            }
            events.push(json!({
                "name": stage.name(), "cat": "stage", "ph": "X",
                "ts": us(span.start_ns), "dur": span.dur_ns() as f64 / 1e3,
                "pid": id, "tid": id, "args": args,
            }));
            if stage == Stage::Executor
                && let Some(planning) = e.verdict.as_ref().and_then(|v| v.planning_ms)
            {
                let plan_ns = e.capture_ns.saturating_add((planning * 1e6).round() as u64);
                if (span.start_ns..=span.end_ns).contains(&plan_ns) {
                    events.push(json!({
                        "name": "plan", "cat": "planning", "ph": "X",
                        "ts": us(span.start_ns), "dur": (plan_ns - span.start_ns) as f64 / 1e3,
                        "pid": id, "tid": id, "args": {"episode": e.episode, "planning_ms": planning},
                    }));
                }
            }
        }
    }
    json!({
        "traceEvents": events,
        "displayTimeUnit": "ms",
        "otherData": {
            "run": p.path.display().to_string(),
            "planner": p.planner,
            "budget_ms": p.budget_ms,
            "origin_ns": p.origin_ns,
        },
    })
}

#[cfg(test)]
mod tests {
    use record::Kind;

    use crate::testing::{episode, write};
    use crate::{Stage, profile};

    #[test]
    fn the_trace_is_trace_event_json_with_a_track_per_process() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut eps: Vec<_> = (0..3)
            .map(|i| {
                episode(
                    i + 1,
                    1_000_000_000 * (5 + i),
                    [1.0, 100.0, 20.0, 50.0, 300.0],
                    [0.0, 0.5, 0.2, 0.3, 1.0],
                )
            })
            .collect();
        eps[2].stages[4] = None;
        write(&path, Kind::Run, &eps);
        let p = profile(&record::read(&path).unwrap(), 1000.0).unwrap();
        let text = serde_json::to_string(&super::chrome_trace(&p)).unwrap();
        let trace: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
        let events = trace["traceEvents"].as_array().expect("traceEvents is an array");
        let mut names = std::collections::BTreeMap::new();
        let (mut stages, mut plans) = (0, 0);
        for e in events {
            // Required of every event: name, ph, ts, pid, tid.
            assert!(e["name"].is_string() && e["ph"].is_string(), "{e}");
            assert!(e["ts"].as_f64().is_some_and(|ts| ts >= 0.0), "{e}");
            assert!(e["pid"].is_u64() && e["tid"].is_u64(), "{e}");
            match e["ph"].as_str().unwrap() {
                "M" => {
                    assert!(e["args"].is_object(), "{e}");
                    if e["name"] == "process_name" {
                        names.insert(
                            e["pid"].as_u64().unwrap(),
                            e["args"]["name"].as_str().unwrap().to_string(),
                        );
                    }
                }
                "X" => {
                    assert!(e["dur"].as_f64().is_some_and(|d| d >= 0.0) && e["cat"].is_string(), "{e}");
                    let pid = e["pid"].as_u64().unwrap();
                    assert!((1..=5).contains(&pid) && e["tid"] == e["pid"], "{e}");
                    if e["cat"] == "stage" {
                        stages += 1;
                        // ts and dur are the header times in µs from the origin.
                        let stage = Stage::ALL[pid as usize - 1];
                        assert_eq!(e["name"], stage.name());
                        let ep = &p.episodes[e["args"]["episode"].as_u64().unwrap() as usize - 1];
                        let span = ep.span(stage).unwrap();
                        assert_eq!(e["ts"].as_f64().unwrap(), (span.start_ns - p.origin_ns) as f64 / 1e3);
                        assert_eq!(e["dur"].as_f64().unwrap(), span.dur_ns() as f64 / 1e3);
                    } else {
                        plans += 1;
                    }
                }
                other => panic!("unexpected phase {other}"),
            }
        }
        let processes: Vec<&str> = names.values().map(String::as_str).collect();
        assert_eq!(processes, ["camera-replay", "perception", "grasp", "sampler", "executor"]);
        assert_eq!((stages, plans), (14, 2));
        assert_eq!(trace["displayTimeUnit"], "ms");
    }
}
