//! The launched process graph end to end: `reorient launch` on bundled scenes, `reorient replay
//! --verify`, a process killed mid-run, and bad input. Each run is its own iceoryx2 domain
//! (`reorient launch` names it after its pid and clock), so these tests run side by side.
//!
//! The graph's processes are separate binary crates: the first test to need them builds them
//! with the cargo that runs the tests, into the same target directory as the `reorient` under
//! test (which looks for them next to itself).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use bridge::outside::{self, Credentials};

mod common;

/// The robot's exchange with the world: any number of messages per episode.
const EXCHANGE: [msgs::Topic; 3] =
    [msgs::Topic::MotionPlan, msgs::Topic::Execution, msgs::Topic::Observation];

fn reorient() -> Command {
    build_processes();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_reorient"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

/// `cargo build --bins` of the process crates, once per test binary.
fn build_processes() {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        let exe = PathBuf::from(env!("CARGO_BIN_EXE_reorient"));
        let profile_dir = exe.parent().unwrap();
        let release = profile_dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(env!("CARGO_MANIFEST_DIR")).args(["build", "--locked", "--workspace", "--bins"]);
        if release {
            cmd.arg("--release");
        }
        let out = cmd.output().expect("run cargo build");
        assert!(
            out.status.success(),
            "building the processes failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for name in [
            "camera-replay",
            "perception",
            "grasp",
            "sampler",
            "executor",
            "world",
            "recorder",
            "bridge",
            "live",
        ] {
            let bin = profile_dir.join(format!("reorient-{name}"));
            assert!(bin.exists(), "{} was not built", bin.display());
        }
    });
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// The summary table's run name (`| r123-456 | ...`).
fn run_name(log: &str) -> String {
    log.lines()
        .filter_map(|l| l.strip_prefix("| r"))
        .find(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
        .map(|rest| format!("r{}", rest.split(' ').next().unwrap()))
        .unwrap_or_else(|| panic!("no summary line in:\n{log}"))
}

/// The run's iceoryx2 files left in shared memory (iceoryx2's per-domain node counter aside).
fn leftovers(run: &str) -> Vec<PathBuf> {
    let prefix = format!("rx_{run}_");
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) && !name.ends_with("global_mgmt") {
                found.push(e.path());
            }
        }
    }
    found
}

/// Episode lines of a launch log: (episode, the line).
fn episode_lines(log: &str) -> Vec<(u64, String)> {
    log.lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("episode ")?;
            Some((rest.split_whitespace().next()?.parse().ok()?, l.to_string()))
        })
        .collect()
}

#[test]
fn launch_records_every_topic_and_replay_reproduces_it() {
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("run.mcap");
    let out = reorient().args(["launch", "--episodes", "2", "--record"]).arg(&run_file).output().unwrap();
    let log = text(&out);
    assert!(out.status.success(), "{log}");

    // One line per episode, each with an outcome.
    let lines = episode_lines(&log);
    assert_eq!(lines.iter().map(|(e, _)| *e).collect::<Vec<_>>(), [1, 2], "{log}");
    for (_, l) in &lines {
        assert!(l.contains("success") || l.contains("failed ("), "an episode without outcome: {l}");
    }
    let run = run_name(&log);
    assert!(log.contains(&format!("shared memory: nothing of run {run} left behind")), "{log}");
    assert_eq!(leftovers(&run), Vec::<PathBuf>::new());

    // Every topic recorded: one message per episode each, and the robot's requests to the
    // world, each episode's ending with its finish.
    let rec = record::read(&run_file).unwrap();
    assert_eq!(rec.kind, record::Kind::Run);
    assert!(!rec.truncated);
    assert_eq!(rec.metadata.get("planner").map(String::as_str), Some("reorientdiff"));
    assert_eq!(rec.metadata.get("regime").map(String::as_str), Some("belief"));
    for topic in msgs::Topic::ALL.into_iter().filter(|t| !EXCHANGE.contains(t)) {
        let episodes: Vec<u64> =
            rec.by_topic(topic).map(|m| msgs::header_of(&m.data).unwrap().episode).collect();
        assert_eq!(episodes, [1, 2], "{}", topic.service_name());
    }
    let plans = rec.of::<msgs::MotionPlan>().unwrap();
    for episode in [1, 2] {
        let last = plans.iter().rfind(|p| p.header.episode == episode).expect("requests");
        assert_eq!(last.request, msgs::request::FINISH, "episode {episode} ends with its finish");
    }
    let answered = rec.of::<msgs::Execution>().unwrap().len() + rec.of::<msgs::Observation>().unwrap().len();
    assert_eq!(answered + 2, plans.len(), "every request but the finishes answered");

    // The graph's outcomes are the library's: each episode's recorded messages, the robot and
    // the world joined in this process, give the outcome the world process published.
    for_each_episode_in_process(&rec);

    // Replaying the run reproduces every message.
    let replayed = dir.path().join("replay.mcap");
    let out =
        reorient().args(["replay", "--verify"]).arg(&run_file).arg("--out").arg(&replayed).output().unwrap();
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("every message identical"), "{log}");
    let again = record::read(&replayed).unwrap();
    assert!(record::compare_masked(&rec, &again, &msgs::Topic::ALL, &record::mask_planning_ms).is_empty());

    // A replay that differs is caught: verify against a run whose outcome was changed.
    let tampered = dir.path().join("tampered.mcap");
    tamper_outcome(&rec, &tampered);
    let out = reorient().args(["replay", "--verify"]).arg(&tampered).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success(), "{log}");
    assert!(log.contains("differs: reorient/outcome"), "{log}");
    assert!(!log.contains("differs: reorient/pose_batch"), "{log}");

    // From a stage on: the recorded scene_task fed in place of perception, which does not run;
    // grasp, sampler and executor re-run and reproduce their messages.
    let out =
        reorient().args(["replay", "--verify", "--from", "scene_task"]).arg(&run_file).output().unwrap();
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(
        log.contains(
            "fed from the recording: scene_task; re-ran and compared: grasp_set, pose_batch, outcome"
        ),
        "{log}"
    );
    assert!(log.contains("every message identical"), "{log}");
    assert!(!log.contains("perception started"), "perception re-ran:\n{log}");
    assert!(log.contains("grasp started") && log.contains("executor started"), "{log}");
    // And the change is still caught from there.
    let out = reorient().args(["replay", "--verify", "--from", "grasp_set"]).arg(&tampered).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success() && log.contains("differs: reorient/outcome"), "{log}");
    assert!(!log.contains("grasp started"), "grasp re-ran:\n{log}");
}

/// Three puts of `bytes` on `key` once `peer` knows a subscriber of it (within 10 s).
fn put_when_matched(peer: &zenoh::Session, key: &str, bytes: &[u8]) -> bool {
    outside::put_when_matched(peer, key, bytes, 3, std::time::Duration::from_secs(10)).unwrap()
}

/// Until `child` exits: `attempt` every 200 ms (it returns true once it has done its part).
fn while_running(child: &mut std::process::Child, mut attempt: impl FnMut() -> bool) -> (usize, bool) {
    let (mut tries, mut done) = (0, false);
    while child.try_wait().unwrap().is_none() {
        if !done {
            tries += 1;
            done = attempt();
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    (tries, done)
}

/// A launch with its output read on threads (so that a full pipe never stalls it) and joined
/// by `finish`.
struct Launched {
    child: std::process::Child,
    out: [std::thread::JoinHandle<String>; 2],
}

impl Launched {
    fn start(cmd: &mut Command) -> Launched {
        let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let read = |r: Box<dyn std::io::Read + Send>| {
            std::thread::spawn(move || {
                let mut text = String::new();
                let mut r = r;
                r.read_to_string(&mut text).unwrap();
                text
            })
        };
        let out =
            [read(Box::new(child.stdout.take().unwrap())), read(Box::new(child.stderr.take().unwrap()))];
        Launched { child, out }
    }

    fn finish(mut self) -> (std::process::ExitStatus, String) {
        let status = self.child.wait().unwrap();
        let [a, b] = self.out;
        (status, a.join().unwrap() + &b.join().unwrap())
    }
}

#[test]
fn a_graph_split_over_two_hosts_gives_the_one_host_messages_and_lets_no_one_else_in() {
    use zenoh::Wait;
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("two-hosts.mcap");
    let certs = dir.path().join("certs");
    let out = reorient().args(["certs", "--hosts", "arm,gpu", "--out"]).arg(&certs).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let run = format!("r{}1", std::process::id());
    let (file, endpoint) = common::two_hosts_on_a_free_port(dir.path());
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/demo.mcap");
    let mut launched = Launched::start(
        reorient()
            .arg("launch")
            .arg(&file)
            .args(["--episodes", "2", "--run", &run, "--certs"])
            .arg(&certs)
            .arg("--record")
            .arg(&run_file)
            .arg("--scenes")
            .arg(&scenes),
    );

    // While it runs: a peer without a certificate, or with another CA's, never connects (so it
    // reads and injects nothing); one with host gpu's own certificate gets in, but what it
    // publishes on host arm's topic and lifecycle key is refused by the access control.
    let (endpoint, ca) = (endpoint.as_str(), certs.join("ca.pem"));
    let (gpu_cert, gpu_key) = (certs.join("gpu.pem"), certs.join("gpu.key"));
    // A certificate named gpu, of another CA.
    let other = dir.path().join("other");
    bridge::certs::Deployment::make("other", &["gpu"]).unwrap().write(&other).unwrap();
    let (other_cert, other_key) = (other.join("gpu.pem"), other.join("gpu.key"));
    let mut strangers_in = 0;
    let (tries, forged) = while_running(&mut launched.child, || {
        strangers_in += outside::connect(endpoint, Credentials::CaOnly(&ca)).is_ok() as usize;
        let foreign = Credentials::Certificate { ca: &ca, certificate: &other_cert, key: &other_key };
        strangers_in += outside::connect(endpoint, foreign).is_ok() as usize;
        let gpu = Credentials::Certificate { ca: &ca, certificate: &gpu_cert, key: &gpu_key };
        let Ok(insider) = outside::connect(endpoint, gpu) else { return false };
        let frames = put_when_matched(&insider, &format!("reorient/{run}/topic/rgbd_frame"), &[0; 64]);
        let signals = put_when_matched(&insider, &format!("reorient/{run}/lifecycle/arm"), &[6, 0, 0, 0, 0]);
        std::thread::sleep(std::time::Duration::from_millis(300));
        insider.close().wait().unwrap();
        assert!(frames && signals, "the hosts' subscribers never showed");
        true
    });
    let (status, log) = launched.finish();
    assert!(status.success(), "{log}");
    assert!(forged, "the run ended before the outside peer with a certificate got in ({tries} tries)\n{log}");
    assert_eq!(strangers_in, 0, "a peer without a certificate connected\n{log}");
    let arm_line = log.lines().find(|l| l.contains("bridge arm: sent ")).unwrap_or_else(|| panic!("{log}"));
    assert!(arm_line.contains("; refused 6 by access control ("), "{arm_line}");
    assert!(arm_line.contains(&format!("3 Put on reorient/{run}/topic/rgbd_frame from peer ")), "{arm_line}");
    assert!(arm_line.contains(&format!("3 Put on reorient/{run}/lifecycle/arm from peer ")), "{arm_line}");
    assert!(arm_line.contains("refused 0 failing the checks"), "{arm_line}");

    // Two launchers, one per host, joined by their bridges; the ending host reports the
    // episodes, the other ends with it; neither domain leaves anything behind.
    assert!(log.contains("bridge arm: joined gpu") && log.contains("bridge gpu: joined arm"), "{log}");
    assert!(
        log.contains("launch: host gpu: run ") && log.contains("its episodes are reported on host arm"),
        "{log}"
    );
    let lines = episode_lines(&log);
    assert_eq!(lines.iter().map(|(e, _)| *e).collect::<Vec<_>>(), [1, 2], "{log}");
    assert_eq!(run_name(&log), run);
    for host in ["arm", "gpu"] {
        assert_eq!(leftovers(&format!("{run}-{host}")), Vec::<PathBuf>::new(), "{host}");
    }
    assert!(log.contains("recording: every published message is in it"), "{log}");
    // What crossed, as each bridge counted it: a frame and a prompt per episode one way, a
    // scene task, grasp set and pose batch per episode back; nothing forged among them.
    assert!(
        log.contains("bridge gpu: sent scene_task 2 (") && log.contains("received rgbd_frame 2 ("),
        "{log}"
    );

    // The recording holds every topic of both hosts, one message per episode each, the gpu
    // host's as they were published there (the recorder checks their sequence numbers).
    let rec = record::read(&run_file).unwrap();
    for topic in msgs::Topic::ALL.into_iter().filter(|t| !EXCHANGE.contains(t)) {
        let episodes: Vec<u64> =
            rec.by_topic(topic).map(|m| msgs::header_of(&m.data).unwrap().episode).collect();
        assert_eq!(episodes, [1, 2], "{}", topic.service_name());
    }
    for_each_episode_in_process(&rec);

    // The one-host graph (launch.toml) on the same inputs gives every message the same,
    // outcomes included.
    let out = reorient().args(["replay", "--verify"]).arg(&run_file).output().unwrap();
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("every message identical"), "{log}");
}

#[test]
fn over_loopback_tcp_a_malformed_message_from_the_wire_is_dropped_and_counted_and_the_run_completes() {
    use zenoh::Wait;
    let dir = tempfile::tempdir().unwrap();
    // The shipped two-host graph over plain TCP on a port of its own.
    let file = dir.path().join("two-hosts-tcp.toml");
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch.two-hosts.toml")).unwrap();
    std::fs::write(&file, shipped.replace("quic/127.0.0.1:7447", "tcp/127.0.0.1:7449")).unwrap();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/demo.mcap");
    let run = format!("r{}2", std::process::id());
    let mut launched = Launched::start(
        reorient()
            .arg("launch")
            .arg(&file)
            .args(["--episodes", "2", "--run", &run, "--no-record", "--scenes"])
            .arg(&scenes),
    );
    let key = format!("reorient/{run}/topic/pose_batch");
    let (_, injected) = while_running(&mut launched.child, || {
        let Ok(peer) = outside::connect("tcp/127.0.0.1:7449", Credentials::None) else { return false };
        assert!(put_when_matched(&peer, &key, &[0; 64]), "host arm's subscriber never showed");
        std::thread::sleep(std::time::Duration::from_millis(300));
        peer.close().wait().unwrap();
        true
    });
    let (status, log) = launched.finish();
    assert!(status.success(), "{log}");
    assert!(injected, "the run ended before the message was injected\n{log}");
    assert!(log.contains("bridge arm: plain tcp/ on loopback: the hosts are not authenticated"), "{log}");
    let size = std::mem::size_of::<msgs::PoseBatch>();
    let dropped = format!(
        "bridge arm: dropped a message from a peer on the unauthenticated tcp/ link (the launch file gives it \
         to host gpu): reorient/pose_batch: 64 bytes, a message of this schema is {size}"
    );
    assert_eq!(log.matches(&dropped).count(), 3, "{log}");
    let arm_line = log.lines().find(|l| l.contains("bridge arm: sent ")).unwrap_or_else(|| panic!("{log}"));
    assert!(arm_line.contains("refused 3 failing the checks (3 on host gpu's keys)"), "{arm_line}");
    assert_eq!(episode_lines(&log).iter().map(|(e, _)| *e).collect::<Vec<_>>(), [1, 2], "{log}");
    for host in ["arm", "gpu"] {
        assert_eq!(leftovers(&format!("{run}-{host}")), Vec::<PathBuf>::new(), "{host}");
    }
}

/// A copy of `rec` at `path`, its metadata kept, each message passed through `edit` first.
fn rewritten(rec: &record::Recording, path: &Path, mut edit: impl FnMut(&mut record::Message)) {
    let meta: Vec<(String, String)> = rec
        .metadata
        .iter()
        .filter(|(k, _)| *k != "kind" && *k != "schema_version")
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let options = record::RecorderOptions { foxglove: false, metadata: meta, ..Default::default() };
    let mut w = record::Recorder::create(path, options).unwrap();
    for m in &rec.messages {
        let mut m = m.clone();
        edit(&mut m);
        w.record(m).unwrap();
    }
    w.finish().unwrap();
}

/// A copy of `rec` whose first outcome claims the opposite result.
fn tamper_outcome(rec: &record::Recording, path: &Path) {
    let mut flipped = false;
    rewritten(rec, path, |m| {
        if m.topic == msgs::Topic::Outcome && !flipped {
            let mut o = msgs::from_bytes::<msgs::Outcome>(&m.data).unwrap();
            o.success ^= 1;
            m.data = msgs::bytes_of(&*o).to_vec();
            flipped = true;
        }
    });
}

#[test]
fn a_killed_process_is_restarted_and_its_episode_reported() {
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("executor-killed.mcap");
    let (log, _) = launch_killing(3, &run_file, |e| (e == 1).then_some(Kill::ExecutorInNext));
    assert!(log.contains("test: killed executor"), "{log}");
    assert!(log.contains("launch: executor exited, restarting"), "{log}");

    let lines = episode_lines(&log);
    let line = |e: u64| lines.iter().find(|(n, _)| *n == e).map(|(_, l)| l.clone()).unwrap_or_default();
    assert!(line(2).contains("FAILED") && line(2).contains("interrupted: executor died"), "{log}");
    assert!(line(3).contains("success") || line(3).contains("failed ("), "episode 3 has no outcome:\n{log}");
    assert!(log.contains("restarted: executor"), "{log}");
    let run = run_name(&log);
    assert_eq!(leftovers(&run), Vec::<PathBuf>::new(), "{log}");
}

#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();

    // A malformed launch file: the line and the field.
    let bad = dir.path().join("launch.toml");
    let good = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch.toml")).unwrap();
    std::fs::write(&bad, good.replacen("restart = \"never\"", "restart = \"sometimes\"", 1)).unwrap();
    let out = reorient().arg("launch").arg(&bad).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    let line = good.lines().position(|l| l.contains("restart = \"never\"")).unwrap() + 1;
    assert!(log.contains(&format!("launch.toml:{line}: field `process[0].restart`")), "{log}");
    assert!(log.contains("sometimes"), "{log}");

    // A missing binary.
    std::fs::write(&bad, good.replacen("reorient-grasp", "reorient-grasp-missing", 1)).unwrap();
    let out =
        reorient().arg("launch").arg(&bad).arg("--scenes").arg("recordings/demo.mcap").output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("reorient-grasp-missing"), "{log}");

    // An MCAP file that is not a scene set: a recorded run, and a file of someone else's.
    let run = dir.path().join("run.mcap");
    let options = record::RecorderOptions { foxglove: false, ..Default::default() };
    let mut w = record::Recorder::create(&run, options).unwrap();
    let mut outcome = msgs::zeroed::<msgs::Outcome>();
    outcome.header = msgs::Header::new(msgs::Topic::Outcome, 1, 0, 0, 0);
    w.record(record::Message::encode(&*outcome, 1)).unwrap();
    w.finish().unwrap();
    let out = reorient().args(["launch", "--no-record", "--scenes"]).arg(&run).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("not a scene set (a recorded run"), "{log}");
    let foreign = dir.path().join("foreign.mcap");
    std::fs::write(&foreign, b"\x89MCAP0\r\nnot really").unwrap();
    let out = reorient().args(["launch", "--no-record", "--scenes"]).arg(&foreign).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("foreign.mcap"), "{log}");

    // A scene set as the run to replay.
    let out = reorient().args(["replay", "--verify", "recordings/demo.mcap"]).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("not a recorded run"), "{log}");

    // Over tls/: one host of a graph without its certificate, and hosts that name files beside
    // hosts that do not (a throw-away CA would not have signed theirs).
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/demo.mcap");
    let two =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch.two-hosts.toml")).unwrap();
    let file = dir.path().join("two.toml");
    std::fs::write(&file, &two).unwrap();
    let out = reorient()
        .arg("launch")
        .arg(&file)
        .args(["--host", "arm", "--run", "r1", "--scenes"])
        .arg(&scenes)
        .output()
        .unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("host arm: authenticated (quic/, tls/) endpoints need its certificate"), "{log}");
    let named = "[host.arm]\nca = \"c/ca.pem\"\ncertificate = \"c/arm.pem\"\nkey = \"c/arm.key\"\n";
    std::fs::write(&file, two.replace("[host.arm]\n", named)).unwrap();
    let out = reorient().arg("launch").arg(&file).args(["--scenes"]).arg(&scenes).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("hosts gpu name no certificate files while others do"), "{log}");
}

#[test]
fn bench_refuses_bad_input_before_starting_anything() {
    let dir = tempfile::tempdir().unwrap();
    // An unknown planner, and two the graph's sampler does not run.
    for (planner, says) in [
        ("nope", "unknown planner \"nope\""),
        ("search", "\"search\" runs in-process only"),
        ("reorientbot", "\"reorientbot\" runs in-process only"),
    ] {
        let out = reorient().args(["bench", "recordings/demo.mcap", "--planners", planner]).output().unwrap();
        let log = text(&out);
        assert!(!out.status.success());
        assert!(log.contains(says), "{log}");
    }
    let out = reorient().args(["bench", "recordings/demo.mcap", "--budget-ms", "0"]).output().unwrap();
    assert!(!out.status.success() && text(&out).contains("--budget-ms 0"), "{}", text(&out));
    // An empty scene set (write_scene_set refuses to write one; a recorder does not).
    let empty = dir.path().join("empty.mcap");
    let options =
        record::RecorderOptions { kind: record::Kind::SceneSet, foxglove: false, ..Default::default() };
    record::Recorder::create(&empty, options).unwrap().finish().unwrap();
    let out = reorient().arg("bench").arg(&empty).output().unwrap();
    let log = text(&out);
    assert!(!out.status.success());
    assert!(log.contains("empty.mcap: the scene set is empty"), "{log}");
    // Nothing to run.
    let out = reorient().args(["bench", "--repeat", "0"]).output().unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("--repeat 0"), "{}", text(&out));
}

#[test]
fn bench_runs_each_planner_through_the_graph() {
    let dir = tempfile::tempdir().unwrap();
    // Two episodes of the demo set, one planner, with and without the recorder.
    let set = dir.path().join("two.mcap");
    let entries: Vec<_> =
        record::read_scene_set("recordings/demo.mcap").unwrap().into_iter().take(2).collect();
    record::write_scene_set(&set, &entries, &[("world".into(), "realistic".into())]).unwrap();
    let out_dir = dir.path().join("bench");
    let out = reorient()
        .arg("bench")
        .arg(&set)
        .args(["--planners", "m1m2-grid", "--recorder-overhead", "--out"])
        .arg(&out_dir)
        // A budget no debug build under the other tests' load runs past: the same successes
        // below are the planner's and the recorder's, not the wall clock's.
        .args(["--budget-ms", "600000"])
        .output()
        .unwrap();
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("bench.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{json}");
    for (run, recorder) in runs.iter().zip([true, false]) {
        assert_eq!(run["planner"], "m1m2-grid");
        assert_eq!(run["recorder"], recorder);
        assert_eq!(run["episodes"], 2);
        assert_eq!(run["outcomes"], 2, "{run}");
        assert!(run["stages_ms"]["perception"]["p50"].as_f64().unwrap() > 0.0, "{run}");
    }
    // Deterministic planner, same episodes: the same successes with and without the recorder.
    assert_eq!(runs[0]["success"], runs[1]["success"]);
    assert!(log.contains("recorder overhead, m1m2-grid: end-to-end total over 2 paired episodes"), "{log}");
    let svg = std::fs::read_to_string(out_dir.join("latency.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("m1m2-grid (no recorder)"));
}

/// Keeps every core busy until dropped: one spinning shell per core.
struct Load(Vec<std::process::Child>);

impl Load {
    fn start() -> Load {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let spin = || Command::new("sh").args(["-c", "while :; do :; done"]).spawn().unwrap();
        Load((0..cores).map(|_| spin()).collect())
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn signal(pid: i32, sig: libc::c_int) {
    // SAFETY: kill(2) on a pid of our own child process tree.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill -{sig} {pid}");
}

/// What [`launch_killing`] does once an episode's line is printed.
enum Kill {
    /// SIGKILL the process now.
    Now(&'static str),
    /// SIGKILL the executor once it has part of the next episode and cannot have acted on
    /// it: the sampler is held (SIGSTOP) so that the pose batch cannot come, the kill waits
    /// until the recording holds the next episode's camera frame, then the sampler goes on. The
    /// restarted executor never sees that frame (the bus keeps no history), so the episode is
    /// the dead executor's whatever the machine's speed.
    ExecutorInNext,
}

/// Waits until the recording being written to `file` holds episode `e`'s camera frame (the
/// recorder flushes within a second).
fn wait_for_frame(file: &Path, e: u64) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    loop {
        let recorded = record::read(file).is_ok_and(|rec| {
            rec.by_topic(msgs::Topic::RgbdFrame)
                .any(|m| msgs::header_of(&m.data).is_ok_and(|h| h.episode == e))
        });
        if recorded {
            return;
        }
        assert!(std::time::Instant::now() < deadline, "episode {e}'s frame never reached {}", file.display());
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// `reorient launch --episodes N --record FILE`, killing as `kill(episode)` says once that
/// episode's line is printed; returns the log (kills noted) and the episodes that finished
/// with an outcome.
fn launch_killing(
    episodes: u32,
    file: &Path,
    mut kill: impl FnMut(u64) -> Option<Kill>,
) -> (String, Vec<u64>) {
    let mut child = reorient()
        .args(["launch", "--episodes", &episodes.to_string(), "--record"])
        .arg(file)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let mut pids: std::collections::HashMap<String, i32> = Default::default();
    let (mut log, mut finished) = (String::new(), Vec::new());
    for line in stdout.lines() {
        let line = line.unwrap();
        if let Some(rest) = line.strip_prefix("launch: ")
            && let Some((name, pid)) = rest.split_once(" started (pid ")
        {
            pids.insert(name.to_string(), pid.trim_end_matches(')').parse().unwrap());
        }
        log.push_str(&line);
        log.push('\n');
        if let Some((episode, l)) = episode_lines(&line).pop() {
            if !l.contains("FAILED") && !finished.contains(&episode) {
                finished.push(episode);
            }
            match kill(episode) {
                Some(Kill::Now(name)) => {
                    signal(pids[name], libc::SIGKILL);
                    log.push_str(&format!("test: killed {name} after episode {episode}\n"));
                }
                Some(Kill::ExecutorInNext) => {
                    signal(pids["sampler"], libc::SIGSTOP);
                    wait_for_frame(file, episode + 1);
                    signal(pids["executor"], libc::SIGKILL);
                    signal(pids["sampler"], libc::SIGCONT);
                    log.push_str(&format!("test: killed executor holding episode {}\n", episode + 1));
                }
                None => {}
            }
        }
    }
    child.wait().unwrap();
    (log, finished)
}

/// The soak, part one: episodes through the graph with every core kept busy and two stage
/// processes SIGKILLed mid-episode (which ones drawn from a fixed seed). Every episode is
/// accounted for, every published message is in the recording, and its replay verifies on the
/// episodes that finished.
#[test]
fn under_load_and_stage_kills_every_episode_is_accounted_for_and_nothing_is_lost() {
    use rand::{RngExt, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("soak.mcap");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
    let stages = ["perception", "grasp", "sampler", "executor"];
    let load = Load::start();
    // After episodes 1 and 3 the next one is in flight: a stage dies in it.
    let (log, finished) = launch_killing(6, &run_file, |e| {
        (e == 1 || e == 3).then(|| Kill::Now(stages[rng.random_range(0..stages.len())]))
    });
    drop(load);
    assert_eq!(log.matches("test: killed").count(), 2, "{log}");
    let lines = episode_lines(&log);
    for e in 1..=6u64 {
        let said: Vec<&String> = lines.iter().filter(|(n, _)| *n == e).map(|(_, l)| l).collect();
        assert!(!said.is_empty(), "episode {e} unaccounted for:\n{log}");
        for l in said {
            let accounted = l.contains("success") || l.contains("failed (") || l.contains("interrupted: ");
            assert!(accounted, "episode {e}: {l}\n{log}");
        }
    }
    assert!(finished.len() >= 3, "{finished:?}\n{log}");
    assert!(log.contains("restarted: "), "{log}");
    assert!(log.contains("recording: every published message is in it"), "{log}");
    eprintln!(
        "soak: {} episodes, {} finished, 2 stage kills; {}",
        6,
        finished.len(),
        log.lines().find(|l| l.starts_with("recording: every")).unwrap_or_default()
    );
    let rec = record::read(&run_file).unwrap();
    assert!(!rec.truncated);

    let out = reorient().args(["replay", "--verify"]).arg(&run_file).output().unwrap();
    let replay_log = text(&out);
    assert!(out.status.success(), "ORIGINAL {log}\nREPLAY {replay_log}");
    assert!(replay_log.contains("every message identical"), "{replay_log}");
}

/// The world SIGKILLed as episode 2 starts (camera-replay may hold its frame back until the
/// world is ready, then publish none), the executor as episode 4 starts: each episode is
/// accounted for once, episode 2 for the world and episode 4 for the executor, and the
/// recorder and the launcher agree that nothing published is missing.
#[test]
fn a_world_killed_mid_episode_then_another_process_each_episode_is_accounted_once() {
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("world-killed.mcap");
    let (log, _) = launch_killing(5, &run_file, |e| match e {
        1 => Some(Kill::Now("world")),
        3 => Some(Kill::ExecutorInNext),
        _ => None,
    });
    assert_eq!(log.matches("test: killed").count(), 2, "{log}");
    let lines = episode_lines(&log);
    for e in 1..=5u64 {
        let said: Vec<&String> = lines.iter().filter(|(n, _)| *n == e).map(|(_, l)| l).collect();
        assert_eq!(said.len(), 1, "episode {e} accounted for {} times:\n{log}", said.len());
    }
    let line = |e: u64| lines.iter().find(|(n, _)| *n == e).map(|(_, l)| l.clone()).unwrap_or_default();
    assert!(line(2).contains("interrupted: world died"), "{log}");
    assert!(line(4).contains("interrupted: executor died"), "{log}");
    // The recorder found no gap in any topic's sequence numbers (it would exit 1).
    assert!(log.contains("launch: recorder: stopped by SIGTERM (code 0)"), "{log}");
    assert!(log.contains("recording: every published message is in it"), "{log}");
    let rec = record::read(&run_file).unwrap();
    assert!(!rec.truncated, "{log}");
}

/// The soak, part two: the recorder SIGKILLed under load, past its one-second flush after an
/// episode. The file reads without error and holds that episode on every topic; the launcher
/// says the recorder failed and whether the recording lacks anything published.
#[test]
fn under_load_a_killed_recorder_keeps_every_episode_finished_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("killed.mcap");
    let load = Load::start();
    let (log, finished) = launch_killing(3, &run_file, |e| {
        (e == 1).then(|| {
            std::thread::sleep(std::time::Duration::from_millis(1500));
            Kill::Now("recorder")
        })
    });
    drop(load);
    assert!(log.contains("test: killed recorder"), "{log}");
    assert!(log.contains("recorder failed for good"), "{log}");
    assert!(finished.contains(&1), "{log}");
    let rec = record::read(&run_file).unwrap();
    assert!(rec.truncated, "killed before its summary");
    // Every topic of episode 1, its requests to the world among them.
    for topic in
        msgs::Topic::ALL.into_iter().filter(|&t| t == msgs::Topic::MotionPlan || !EXCHANGE.contains(&t))
    {
        let episodes: Vec<u64> =
            rec.by_topic(topic).map(|m| msgs::header_of(&m.data).unwrap().episode).collect();
        assert!(episodes.contains(&1), "{}: {episodes:?}", topic.service_name());
    }
    // `reorient profile` reads it too, and says it is cut short.
    let out = reorient().arg("profile").arg(&run_file).output().unwrap();
    let profile_log = text(&out);
    assert!(out.status.success() && profile_log.contains("TRUNCATED"), "{profile_log}");
    // The launcher holds the file against what was published: complete, or what it lacks.
    assert!(
        log.contains("recording: every published message is in it")
            || log.contains("recording: the recording lacks"),
        "{log}"
    );
}

/// Re-runs every episode of a belief-regime run in this process, twice, and checks that each
/// gives the outcome the world process published, its header and measured planning time aside:
/// the robot and the world joined directly (`pipeline::robot::act` against
/// `simworld::simulator::WorldStage`) on the recorded messages; and the whole episode from its
/// scene truth alone through the stages `reorient episode` and `eval` run
/// (`simworld::local`), which also reproduce the recorded perception, grasp and sampler
/// messages.
fn for_each_episode_in_process(rec: &record::Recording) {
    use simworld::simulator::{DirectLink, WorldStage};
    fn of<T: msgs::Message>(rec: &record::Recording, episode: u64) -> Box<T> {
        let all = rec.of::<T>().unwrap();
        all.into_iter().find(|m| m.header().episode == episode).expect("recorded")
    }
    /// A message's bytes past its header (which carries times and sequence numbers).
    fn body<T: msgs::Message + msgs::Zeroable>(m: &T) -> Vec<u8> {
        msgs::bytes_of(m)[std::mem::size_of::<msgs::Header>()..].to_vec()
    }
    let catalogue = world::Catalogue::builtin();
    let kind = planner::Kind::by_name(&rec.metadata["planner"]).expect("a learned planner");
    let manifest = models::Manifest::load(&models::env_models_dir()).expect("models");
    let mut local =
        simworld::local::LocalGraph::open(kind, &manifest, 1, &catalogue, world::Realism::Realistic)
            .expect("stages");
    for recorded in rec.of::<msgs::Outcome>().unwrap() {
        let episode = recorded.header.episode;
        let (frame, prompt) = (of::<msgs::RgbdFrame>(rec, episode), of::<msgs::TaskPrompt>(rec, episode));
        let (task, grasps) = (of::<msgs::SceneTask>(rec, episode), of::<msgs::GraspSet>(rec, episode));
        let batch = of::<msgs::PoseBatch>(rec, episode);
        let truth = of::<msgs::SceneTruth>(rec, episode);
        let mut stage = WorldStage::new(&catalogue, world::Realism::Realistic);
        stage.begin(&truth).unwrap();
        let mut link = DirectLink::new(&mut stage, task.header);
        let inputs = pipeline::robot::Inputs {
            frame: &frame,
            prompt: &prompt,
            task: &task,
            grasps: &grasps,
            batch: &batch,
        };
        pipeline::robot::act(&catalogue, kind, &inputs, &mut link).unwrap();
        let mut mine = *link.outcome.take().expect("an outcome");
        (mine.header, mine.planning_ms) = (recorded.header, recorded.planning_ms);
        assert!(
            msgs::bytes_of(&mine) == msgs::bytes_of(&*recorded),
            "episode {episode}: in-process {mine:?}, graph {recorded:?}"
        );

        // From the truth alone, as `reorient episode --seed S --task-index T --episode-seed K`.
        let scene = scene::Scene::generate(&catalogue, truth.scene_seed).unwrap();
        let (task_index, seed) = (truth.task_index as usize, truth.header.seed);
        let m = local.upstream(&catalogue, &scene, task_index, seed).unwrap();
        assert!(body(&*m.frame) == body(&*frame), "episode {episode}: the frame differs");
        assert!(body(&*m.task) == body(&*task), "episode {episode}: scene_task differs");
        assert!(body(&*m.grasps) == body(&*grasps), "episode {episode}: grasp_set differs");
        assert!(body(&*m.batch) == body(&*batch), "episode {episode}: pose_batch differs");
        let o = local.run(&catalogue, &scene, task_index, seed, episode::Regime::Belief).unwrap();
        assert_is_recorded(
            &o,
            &recorded,
            &format!("episode {episode} (scene {}, task {task_index}, seed {seed})", scene.seed),
        );
    }
}

/// The in-process outcome `o` is the recorded one: flags, failure, candidates, reorientations
/// and the AUC to the bit.
fn assert_is_recorded(o: &episode::Outcome, recorded: &msgs::Outcome, what: &str) {
    let failure = recorded.failure.as_str("failure").unwrap();
    assert_eq!(
        (o.success, o.place_success, o.reorient_success, o.failure.map_or("", |f| f.name())),
        (recorded.success != 0, recorded.place_success != 0, recorded.reorient_success != 0, failure),
        "{what}"
    );
    assert_eq!(
        (o.candidates_tried as u32, o.reorientations as u32),
        (recorded.candidates_tried, recorded.reorientations),
        "{what}"
    );
    assert_eq!(o.auc.map(f32::to_bits), recorded.auc.is_finite().then_some(recorded.auc.to_bits()), "{what}");
}

#[test]
fn an_oracle_launch_gives_the_in_process_oracle_outcomes() {
    let dir = tempfile::tempdir().unwrap();
    let run_file = dir.path().join("oracle.mcap");
    let out = reorient()
        .args(["launch", "--episodes", "3", "--regime", "oracle", "--record"])
        .arg(&run_file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let rec = record::read(&run_file).unwrap();
    assert_eq!(rec.metadata.get("regime").map(String::as_str), Some("oracle"));
    // The world planned on the truth; the robot sent nothing.
    assert!(rec.of::<msgs::MotionPlan>().unwrap().is_empty());
    let catalogue = world::Catalogue::builtin();
    let kind = planner::Kind::by_name(&rec.metadata["planner"]).expect("a learned planner");
    let manifest = models::Manifest::load(&models::env_models_dir()).expect("models");
    let mut local =
        simworld::local::LocalGraph::open(kind, &manifest, 1, &catalogue, world::Realism::Realistic)
            .expect("stages");
    let truths = rec.of::<msgs::SceneTruth>().unwrap();
    let outcomes = rec.of::<msgs::Outcome>().unwrap();
    assert_eq!(outcomes.len(), 3);
    for recorded in outcomes {
        let episode = recorded.header.episode;
        let truth = truths.iter().find(|t| t.header.episode == episode).expect("its truth");
        let scene = scene::Scene::generate(&catalogue, truth.scene_seed).unwrap();
        let (task_index, seed) = (truth.task_index as usize, truth.header.seed);
        let o = local.run(&catalogue, &scene, task_index, seed, episode::Regime::Oracle).unwrap();
        assert_is_recorded(
            &o,
            &recorded,
            &format!("episode {episode} (scene {}, task {task_index}, seed {seed})", scene.seed),
        );
    }
}

/// A copy of `rec` whose `topic` messages say their stage ended `by_ns` later.
fn slow_stage(rec: &record::Recording, topic: msgs::Topic, by_ns: u64, path: &Path) {
    let at = std::mem::offset_of!(msgs::Header, stage_end_ns);
    rewritten(rec, path, |m| {
        if m.topic == topic {
            let end = msgs::header_of(&m.data).unwrap().stage_end_ns + by_ns;
            m.data[at..at + 8].copy_from_slice(&end.to_ne_bytes());
            m.publish_time_ns = end;
        }
    });
}

#[test]
fn compare_passes_two_runs_and_flags_a_slowed_stage_and_a_changed_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    for run in [&a, &b] {
        let out = reorient().args(["launch", "--episodes", "4", "--record"]).arg(run).output().unwrap();
        assert!(out.status.success(), "{}", text(&out));
    }
    let compare = |x: &Path, y: &Path, flags: &[&str]| {
        let out = reorient().arg("compare").arg(x).arg(y).args(flags).output().unwrap();
        (out.status.success(), text(&out), out.stdout)
    };

    // Two runs of the same commit and inputs: nothing crossed, the same outcomes and messages.
    let (ok, log, _) = compare(&a, &b, &["--max-slowdown", "20", "--max-success-drop", "0"]);
    assert!(ok, "{log}");
    assert!(log.contains(": 0 crossed") && !log.contains("CROSSED"), "{log}");
    assert!(log.contains("0 of 4 matched episodes changed"), "{log}");
    assert!(log.contains("every message identical"), "{log}");

    // The grasp stage 200 ms slower in every episode: flagged, and the command fails. Four
    // episodes against four give p = 0.030 at best, so at alpha 0.05.
    let slowed = dir.path().join("slowed.mcap");
    let rec = record::read(&a).unwrap();
    slow_stage(&rec, msgs::Topic::GraspSet, 200_000_000, &slowed);
    let (ok, log, _) = compare(&a, &slowed, &["--max-slowdown", "20", "--alpha", "0.05"]);
    assert!(!ok, "{log}");
    assert!(log.contains("CROSSED slowdown: reorientdiff grasp: median"), "{log}");
    assert_eq!(log.matches("CROSSED").count(), 1, "only the grasp stage: {log}");
    assert!(log.contains("error: 1 threshold crossed: slowdown of reorientdiff grasp"), "{log}");
    assert!(log.contains("every message identical"), "timestamps are masked: {log}");

    // Episode 1's outcome flipped: listed, and the first difference named down to its field.
    let flipped = dir.path().join("flipped.mcap");
    tamper_outcome(&rec, &flipped);
    let (ok, log, stdout) = compare(&a, &flipped, &["--json"]);
    assert!(ok, "{log}");
    let j: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    let changed = j["changed"].as_array().unwrap();
    assert_eq!(changed.len(), 1, "{j}");
    assert_eq!(changed[0]["episode"], "1");
    assert_ne!(changed[0]["a"], changed[0]["b"]);
    let first = &j["messages"]["first"];
    assert_eq!((first["topic"].as_str(), first["episode"].as_u64()), (Some("reorient/outcome"), Some(1)));
    assert_eq!(first["field"], "success", "{first}");
    let (_, log, _) = compare(&a, &flipped, &[]);
    assert!(
        log.contains("first message that differs: reorient/outcome message 0 (episode 1): field `success`"),
        "{log}"
    );
}
