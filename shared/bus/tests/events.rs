//! Wake-ups, lifecycle signals, the launcher's environment and dead-node cleanup.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use bus::{
    Domain, Lifecycle, LifecycleEvent, LifecycleListener, ProcessEnv, Publisher, Signal, Sizes, Subscriber,
    Waiter, Wake,
};
use msgs::{Outcome, Topic};

fn domain() -> Domain {
    static N: AtomicUsize = AtomicUsize::new(0);
    let name = format!("ev-{}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed));
    Domain::new(&name).expect("domain")
}

const GENEROUS: Duration = Duration::from_secs(20);

#[test]
fn a_waiter_wakes_on_data_from_another_thread_and_times_out_without() {
    let domain = domain();
    let node = domain.node("sub").expect("node");
    let sub = Subscriber::<Outcome>::new(&node, Topic::Outcome, Sizes::default()).expect("subscriber");
    let waiter = Waiter::new(&domain).expect("waiter");
    let _attached = waiter.attach(&sub).expect("attach");
    assert_eq!(waiter.wait(Duration::from_millis(50)).expect("wait"), Wake::Timeout);

    let name = domain.name().to_string();
    let (done, received) = std::sync::mpsc::channel::<()>();
    let publisher = std::thread::spawn(move || {
        let domain = Domain::new(&name).expect("domain");
        let node = domain.node("pub").expect("node");
        let publ = Publisher::<Outcome>::new(&node, Topic::Outcome, Sizes::default()).expect("publisher");
        std::thread::sleep(Duration::from_millis(50));
        let n = publ.publish_in_place(|o| o.header.episode = 42).expect("published");
        // Unread samples vanish with their publisher: stay until the subscriber has it.
        let _ = received.recv();
        n
    });
    let start = Instant::now();
    let got = loop {
        assert!(start.elapsed() < GENEROUS, "no wake-up");
        if waiter.wait(GENEROUS).expect("wait") == Wake::Data
            && let Some(s) = sub.receive().expect("receive")
        {
            break s.header.episode;
        }
    };
    assert_eq!(got, 42);
    done.send(()).expect("publisher thread alive");
    assert_eq!(publisher.join().expect("publisher thread"), 1);
    assert!(sub.receive().expect("receive").is_none());
    // The wake-up was drained with the data: nothing is left to wake us.
    assert_eq!(waiter.wait(Duration::from_millis(50)).expect("wait"), Wake::Timeout);
}

#[test]
fn lifecycle_signals_arrive_with_their_process_index() {
    let domain = domain();
    let (launcher, child) = (domain.node("launcher").expect("node"), domain.node("child").expect("node"));
    let listener = LifecycleListener::new(&domain, &launcher).expect("listener");
    let lifecycle = Lifecycle::new(&domain, &child, 5).expect("lifecycle");
    lifecycle.ready().expect("ready");
    lifecycle.heartbeat().expect("heartbeat");
    lifecycle.world_ready().expect("world ready");
    listener.notify_restarted(7).expect("restarted");
    let mut events = Vec::new();
    let start = Instant::now();
    while events.len() < 4 && start.elapsed() < GENEROUS {
        events.extend(listener.wait(GENEROUS).expect("wait"));
    }
    events.sort_by_key(|e| (e.index, e.signal as usize));
    assert_eq!(
        events,
        [
            LifecycleEvent { index: 5, signal: Signal::Ready },
            LifecycleEvent { index: 5, signal: Signal::Heartbeat },
            LifecycleEvent { index: 5, signal: Signal::WorldReady },
            LifecycleEvent { index: 7, signal: Signal::Restarted },
        ]
    );
    assert!(listener.wait(Duration::ZERO).expect("wait").is_empty());
    assert!(Lifecycle::new(&domain, &child, 99).expect("lifecycle").ready().is_err(), "index out of range");
}

#[test]
fn process_env_errors_name_the_variable() {
    let env = |vars: &'static [(&'static str, &'static str)]| {
        move |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    };
    let ok = ProcessEnv::from_lookup(env(&[
        ("REORIENT_RUN", "run1"),
        ("REORIENT_PROCESS", "grasp"),
        ("REORIENT_PROCESS_INDEX", "2"),
    ]))
    .expect("complete");
    assert_eq!(ok, ProcessEnv { run: "run1".into(), name: "grasp".into(), index: 2 });
    let err = ProcessEnv::from_lookup(env(&[("REORIENT_RUN", "run1")])).expect_err("missing").to_string();
    assert!(err.contains("REORIENT_PROCESS") && err.contains("not set"), "{err}");
    let err = ProcessEnv::from_lookup(env(&[
        ("REORIENT_RUN", "run1"),
        ("REORIENT_PROCESS", "grasp"),
        ("REORIENT_PROCESS_INDEX", "two"),
    ]))
    .expect_err("invalid")
    .to_string();
    assert!(err.contains("REORIENT_PROCESS_INDEX") && err.contains("\"two\""), "{err}");
}

#[test]
fn a_domain_leaves_nothing_once_everything_is_dropped() {
    let domain = domain();
    {
        let (a, b) = (domain.node("a").expect("node"), domain.node("b").expect("node"));
        let publ = Publisher::<Outcome>::new(&a, Topic::Outcome, Sizes::default()).expect("publisher");
        let sub = Subscriber::<Outcome>::new(&b, Topic::Outcome, Sizes::default()).expect("subscriber");
        let waiter = Waiter::new(&domain).expect("waiter");
        let _attached = waiter.attach(&sub).expect("attach");
        let listener = LifecycleListener::new(&domain, &a).expect("listener");
        let _attached_too = waiter.attach(&listener).expect("attach");
        Lifecycle::new(&domain, &b, 0).expect("lifecycle").ready().expect("ready");
        publ.publish_in_place(|_| {}).expect("published");
        assert_eq!(waiter.wait(GENEROUS).expect("wait"), Wake::Data);
        assert!(!domain.leftovers().is_empty(), "a live domain has files");
    }
    assert_eq!(domain.leftovers(), Vec::<std::path::PathBuf>::new());
}

/// In the re-executed child: open ports in the domain named by the variable, say so, and wait
/// to be killed.
const CHILD: &str = "BUS_TEST_DEAD_NODE_DOMAIN";

#[test]
fn a_killed_process_is_cleaned_up_once_reaped() {
    if let Ok(name) = std::env::var(CHILD) {
        let domain = Domain::new(&name).expect("domain");
        let node = domain.node("doomed").expect("node");
        let _p = Publisher::<Outcome>::new(&node, Topic::Outcome, Sizes::default()).expect("publisher");
        let _s = Subscriber::<Outcome>::new(&node, Topic::Outcome, Sizes::default()).expect("subscriber");
        let _l = Lifecycle::new(&domain, &node, 1).expect("lifecycle");
        println!("ports open");
        std::thread::sleep(GENEROUS * 3);
        return;
    }
    let domain = domain();
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args(["--exact", "a_killed_process_is_cleaned_up_once_reaped", "--nocapture", "--test-threads=1"])
        .env(CHILD, domain.name())
        .stdout(Stdio::piped())
        .spawn()
        .expect("child");
    let stdout = child.stdout.take().expect("stdout");
    let opened = BufReader::new(stdout).lines().map_while(Result::ok).any(|l| l.contains("ports open"));
    assert!(opened, "the child did not open its ports");
    child.kill().expect("kill");
    child.wait().expect("reaped");
    assert!(!domain.leftovers().is_empty(), "the killed child left its files");
    assert!(domain.cleanup_dead_nodes().expect("cleanup") >= 1);
    assert_eq!(domain.leftovers(), Vec::<std::path::PathBuf>::new());
}
