//! The supervisor against real child processes (`launch-test-child`), each test in its own domain.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use launch::{Config, Ending, Event, LogLine, Supervisor, Vars};

const CHILD: &str = env!("CARGO_BIN_EXE_launch-test-child");

fn run_name() -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("test-{}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

/// A `[[process]]` running the test child with `args`.
fn child(name: &str, args: &[&str], extra: &str) -> String {
    let args: Vec<String> = args.iter().map(|a| format!("{a:?}")).collect();
    format!("[[process]]\nname = {name:?}\ncommand = {CHILD:?}\nargs = [{}]\n{extra}\n", args.join(", "))
}

fn start(processes: &str, run: &str) -> (Supervisor, mpsc::Receiver<LogLine>) {
    let text =
        format!("[run]\nbudget_ms = 1\nstartup_timeout_ms = 30000\nshutdown_timeout_ms = 500\n{processes}");
    let config = Config::parse(&text, "test.toml").expect("config");
    let (tx, rx) = mpsc::channel();
    let log = std::sync::Arc::new(move |line| {
        let _ = tx.send(line);
    });
    let vars = Vars { run: run.into(), ..Vars::default() };
    (Supervisor::new(config, vars, log).expect("supervisor"), rx)
}

/// Polls until `done` holds for the events so far (or a generous minute passes).
fn until(sup: &mut Supervisor, events: &mut Vec<Event>, done: impl Fn(&[Event]) -> bool) {
    let start = Instant::now();
    while !done(events) {
        assert!(start.elapsed() < Duration::from_secs(60), "timed out; events so far: {events:#?}");
        events.extend(sup.poll(Duration::from_millis(200)).expect("poll"));
    }
}

fn pos(events: &[Event], want: impl Fn(&Event) -> bool) -> usize {
    events.iter().position(want).unwrap_or_else(|| panic!("missing event in {events:#?}"))
}

fn ready(name: &'static str) -> impl Fn(&Event) -> bool {
    move |e| matches!(e, Event::Ready { name: n } if n == name)
}

#[test]
fn dependents_wait_for_ready_lines_are_prefixed_and_the_run_ends() {
    let run = run_name();
    let graph =
        child("a", &["--ready-after-ms", "300", "--say", "hello from a"], "publishes = [\"outcome\"]")
            + &child(
                "b",
                &["--exit-after-ms", "100"],
                "after = [\"a\"]\nsubscribes = [\"outcome\"]\nends_run = true",
            );
    let (mut sup, logs) = start(&graph, &run);
    let mut events = Vec::new();
    until(&mut sup, &mut events, |e| e.contains(&Event::RunEnded));
    let b_started = pos(&events, |e| matches!(e, Event::Started { name, .. } if name == "b"));
    assert!(pos(&events, ready("a")) < b_started, "{events:#?}");
    assert!(
        events.iter().any(|e| matches!(e, Event::Exited { name, status } if name == "b" && status.success()))
    );
    let report = sup.shutdown().expect("shutdown");
    assert!(!report.failed);
    assert!(
        matches!(&report.processes[0], (n, Ending::Terminated(s)) if n == "a" && s.success()),
        "{report:?}"
    );
    assert!(matches!(&report.processes[1], (n, Ending::Exited(s)) if n == "b" && s.success()), "{report:?}");
    let lines: Vec<String> =
        logs.try_iter().map(|l| format!("{}{l}", if l.stderr { "E" } else { "O" })).collect();
    assert!(lines.contains(&"O[a] hello from a".to_string()), "{lines:?}");
    assert!(lines.contains(&"E[a] hello from a (stderr)".to_string()), "{lines:?}");
    assert_eq!(sup.domain().leftovers(), Vec::<std::path::PathBuf>::new());
}

#[test]
fn on_failure_restarts_with_back_off_then_fails_for_good() {
    let run = run_name();
    let graph = child(
        "flaky",
        &["--exit-after-ms", "0", "--crash"],
        "restart = { policy = \"on-failure\", max_restarts = 2, backoff_ms = 50 }",
    ) + &child("idle", &[], "ends_run = true");
    let (mut sup, _logs) = start(&graph, &run);
    let domain = bus::Domain::new(&run).expect("domain");
    let node = domain.node("observer").expect("node");
    let observer = bus::LifecycleListener::new(&domain, &node).expect("observer");
    let mut events = Vec::new();
    until(&mut sup, &mut events, |e| e.iter().any(|e| matches!(e, Event::FailedForGood { .. })));
    let restarts: Vec<(u32, u64)> = events
        .iter()
        .filter_map(|e| match e {
            Event::Restarting { name, attempt, after_ms } if name == "flaky" => Some((*attempt, *after_ms)),
            _ => None,
        })
        .collect();
    assert_eq!(restarts, [(1, 50), (2, 100)]);
    let starts =
        events.iter().filter(|e| matches!(e, Event::Started { name, .. } if name == "flaky")).count();
    assert_eq!(starts, 3);
    assert!(sup.failed());
    // A crash loop ends the run, though `idle` would run on.
    until(&mut sup, &mut events, |e| e.contains(&Event::RunEnded));
    let failed_at = pos(&events, |e| matches!(e, Event::FailedForGood { name, .. } if name == "flaky"));
    assert!(failed_at < pos(&events, |e| *e == Event::RunEnded), "{events:#?}");
    let restarted = observer.wait(Duration::ZERO).expect("observe");
    assert!(restarted.iter().any(|e| e.index == 0 && e.signal == bus::Signal::Restarted), "{restarted:?}");
    drop((observer, node));
    let report = sup.shutdown().expect("shutdown");
    assert!(report.failed);
    assert_eq!(sup.domain().leftovers(), Vec::<std::path::PathBuf>::new(), "crashed nodes are cleaned");
}

#[test]
fn never_means_no_restart_and_a_required_failure_ends_the_run() {
    let (mut sup, _logs) = start(
        &(child("once", &["--exit-after-ms", "0", "--code", "2"], "restart = \"never\"\nrequired = true")
            + &child("idle", &[], "ends_run = true")),
        &run_name(),
    );
    let mut events = Vec::new();
    until(&mut sup, &mut events, |e| e.contains(&Event::RunEnded));
    assert!(events.iter().any(
        |e| matches!(e, Event::FailedForGood { name, status } if name == "once" && status.code() == Some(2))
    ));
    let later = sup.poll(Duration::from_millis(300)).expect("poll");
    assert!(!later.iter().any(|e| matches!(e, Event::Started { name, .. } if name == "once")), "{later:?}");
    assert!(sup.shutdown().expect("shutdown").failed);
}

#[test]
fn shutdown_kills_what_ignores_sigterm() {
    let (mut sup, _logs) = start(
        &(child("polite", &[], "") + &child("stubborn", &["--ignore-term"], "ends_run = true")),
        &run_name(),
    );
    let mut events = Vec::new();
    until(&mut sup, &mut events, |e| e.iter().any(ready("polite")) && e.iter().any(ready("stubborn")));
    let report = sup.shutdown().expect("shutdown");
    assert!(matches!(&report.processes[0], (_, Ending::Terminated(s)) if s.success()), "{report:?}");
    assert_eq!(report.processes[1], ("stubborn".to_string(), Ending::Killed));
    assert_eq!(sup.domain().leftovers(), Vec::<std::path::PathBuf>::new());
}

#[test]
fn missing_binaries_and_silent_processes_are_named() {
    let config = |command: &str| {
        let text = format!(
            "[run]\nbudget_ms = 1\n[[process]]\nname = \"p\"\ncommand = {command:?}\nends_run = true\n"
        );
        Config::parse(&text, "test.toml").expect("config")
    };
    let vars = || Vars { run: run_name(), ..Vars::default() };
    let err = Supervisor::new(config("no-such-reorient-binary"), vars(), launch::stdout_sink())
        .err()
        .expect("missing");
    let err = err.to_string();
    assert!(err.contains("`no-such-reorient-binary` not found") && err.contains("PATH"), "{err}");
    let err = Supervisor::new(config("bin/nothing"), vars(), launch::stdout_sink()).err().expect("missing");
    assert!(err.to_string().contains("./bin/nothing"), "{err}");

    let text = format!(
        "[run]\nbudget_ms = 1\nstartup_timeout_ms = 300\n{}",
        child("mute", &["--no-ready"], "ends_run = true")
    );
    let config = Config::parse(&text, "test.toml").expect("config");
    let mut sup = Supervisor::new(config, vars(), launch::stdout_sink()).expect("supervisor");
    let start = Instant::now();
    let err = loop {
        assert!(start.elapsed() < Duration::from_secs(60), "no startup timeout");
        if let Err(e) = sup.poll(Duration::from_millis(200)) {
            break e.to_string();
        }
    };
    assert!(err.contains("`mute`") && err.contains("startup_timeout_ms"), "{err}");
    sup.shutdown().expect("shutdown");
}
