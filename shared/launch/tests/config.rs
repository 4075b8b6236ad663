//! Launch-file errors name line and field; the shipped launch.toml is valid.

use launch::{Config, Restart};

const HEAD: &str = "[run]\nbudget_ms = 1000\n";

fn err(body: &str) -> String {
    Config::parse(&format!("{HEAD}{body}"), "launch.toml").expect_err("refused").to_string()
}

fn proc(name: &str, extra: &str) -> String {
    format!("\n[[process]]\nname = \"{name}\"\ncommand = \"x\"\n{extra}\n")
}

fn ok_graph(extra_for_b: &str) -> String {
    proc("a", "publishes = [\"outcome\"]")
        + &proc("b", &format!("subscribes = [\"outcome\"]\nends_run = true\n{extra_for_b}"))
}

#[test]
fn the_shipped_launch_file_is_valid() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch.toml");
    let config = Config::load(path.as_ref()).expect("launch.toml");
    let names: Vec<_> = config.start_order().iter().map(|&i| config.processes[i].name.clone()).collect();
    assert_eq!(names, ["recorder", "world", "executor", "sampler", "grasp", "perception", "camera-replay"]);
    let executor = &config.processes[config.index_of("executor").expect("executor")];
    assert_eq!(executor.restart, Restart::OnFailure { max_restarts: 3, backoff_ms: 200 });
    assert_eq!(config.record.path, "runs/{run}.mcap");
}

#[test]
fn only_the_world_and_the_recorder_read_the_truth() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let config = Config::load(format!("{root}/launch.toml").as_ref()).expect("launch.toml");
    let readers: Vec<_> = config
        .processes
        .iter()
        .filter(|p| p.subscribes.contains(&msgs::Topic::SceneTruth))
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(readers, ["recorder", "world"]);
    // The robot's code does not subscribe to it behind the launch file's back either.
    let executor =
        std::fs::read_to_string(format!("{root}/processes/executor/src/main.rs")).expect("executor");
    assert!(!executor.contains("SceneTruth"), "the executor names the truth topic");
}

#[test]
fn unknown_fields_name_line_and_field() {
    let e = err(&(ok_graph("") + "bogus = 3\n"));
    assert!(e.starts_with("launch.toml:15: field `process[1].bogus`: unknown field `bogus`"), "{e}");
    let e = Config::parse("[run]\nbudget_ms = 1\nspeed = 2\n", "l.toml").expect_err("refused").to_string();
    assert!(e.starts_with("l.toml:3: field `run.speed`"), "{e}");
    let e = err(&ok_graph("restart = { policy = \"on-failure\", max_restarts = -1 }"));
    assert!(e.starts_with("launch.toml:14: field `process[1].restart.max_restarts`"), "{e}");
}

#[test]
fn bad_restart_policies_list_the_allowed_ones() {
    let e = err(&ok_graph("restart = \"always\""));
    assert!(
        e.starts_with("launch.toml:14: field `process[1].restart`: unknown restart policy `always`"),
        "{e}"
    );
    assert!(e.contains("\"never\", \"on-failure\""), "{e}");
}

#[test]
fn cycles_in_after_are_reported() {
    let body = proc("a", "publishes = [\"outcome\"]\nafter = [\"c\"]")
        + &proc("b", "after = [\"a\"]\nends_run = true")
        + &proc("c", "after = [\"b\"]");
    let e = err(&body);
    assert!(
        e.starts_with("launch.toml:8: field `process[0].after`: `after` forms a cycle: a -> c -> b -> a"),
        "{e}"
    );
    let e = err(&ok_graph("after = [\"nobody\"]"));
    assert!(e.starts_with("launch.toml:14: field `process[1].after[0]`: `nobody` is not"), "{e}");
}

#[test]
fn topics_must_exist_and_have_a_publisher() {
    let e = err(&ok_graph("publishes = [\"frames\"]"));
    assert!(e.starts_with("launch.toml:14: field `process[1].publishes[0]`: unknown topic `frames`"), "{e}");
    assert!(e.contains("rgbd_frame"), "{e}");
    let e =
        err(&ok_graph("subscribes = [\"outcome\", \"grasp_set\"]")
            .replace("subscribes = [\"outcome\"]\n", ""));
    assert!(
        e.starts_with("launch.toml:13: field `process[1].subscribes[1]`: no process publishes `grasp_set`"),
        "{e}"
    );
}

#[test]
fn placeholders_must_be_known() {
    let e = err(&ok_graph("args = [\"--out\", \"{record}\", \"--speed={sped}\"]"));
    assert!(e.starts_with("launch.toml:14: field `process[1].args[2]`: unknown placeholder `{sped}`"), "{e}");
    let e = err(&ok_graph("env = { X = \"{runn}\" }"));
    assert!(e.starts_with("launch.toml:14: field `process[1].env.X`"), "{e}");
}

#[test]
fn exactly_one_process_ends_the_run() {
    let e =
        err(&ok_graph("").replace("publishes = [\"outcome\"]", "publishes = [\"outcome\"]\nends_run = true"));
    assert!(e.starts_with("launch.toml:14: field `process[1].ends_run`: only one process"), "{e}");
    let e = err(&ok_graph("").replace("ends_run = true", ""));
    assert!(e.contains("field `process`: no process has `ends_run = true`"), "{e}");
    let e = err(&(ok_graph("") + &proc("a", "")));
    assert!(e.contains("field `process[2].name`: duplicate process name `a`"), "{e}");
}

#[test]
fn start_order_follows_after_then_file_order() {
    let body = proc("late", "after = [\"mid\"]\nends_run = true")
        + &proc("first", "")
        + &proc("mid", "after = [\"first\"]")
        + &proc("free", "");
    let config = Config::parse(&format!("{HEAD}{body}"), "launch.toml").expect("valid");
    assert_eq!(config.start_order(), [1, 2, 0, 3]);
}

/// `ok_graph` on two hosts: `a` (publishing outcome) on `x`, `b` on `y`.
fn two_hosts(host_tables: &str) -> String {
    host_tables.to_string()
        + &proc("a", "publishes = [\"outcome\"]\nhost = \"x\"")
        + &proc("b", "subscribes = [\"outcome\"]\nends_run = true\nhost = \"y\"")
}

const TABLES: &str =
    "[host.x]\nlisten = [\"tcp/127.0.0.1:7447\"]\n[host.y]\nconnect = [\"tcp/127.0.0.1:7447\"]\n";

#[test]
fn the_shipped_two_host_file_splits_the_graph_at_perception() {
    use msgs::Topic::*;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch.two-hosts.toml");
    let config = Config::load(path.as_ref()).expect("launch.two-hosts.toml");
    let one = Config::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch.toml").as_ref())
        .expect("launch.toml");
    let names = |c: &Config| c.processes.iter().map(|p| p.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&config), names(&one), "the same processes in the same order");
    let arm = config.crossings("arm");
    assert_eq!(arm.send, [RgbdFrame, TaskPrompt]);
    assert_eq!(arm.receive, [SceneTask, GraspSet, PoseBatch]);
    let gpu = config.crossings("gpu");
    assert_eq!((gpu.send, gpu.receive), (arm.receive, arm.send));
    assert_eq!(config.ending_host(), Some("arm"));

    // Each host's bridge comes after the file's processes, starts before its host's others,
    // forwards the crossings and relays its host's lifecycle indices; the host without the
    // ending process ends with the other host.
    let bridged = config.with_bridges();
    assert_eq!(names(&bridged)[7..], ["bridge-arm", "bridge-gpu"]);
    for p in &bridged.processes[..7] {
        assert_eq!(p.after[0], launch::bridge_name(p.host.as_deref().unwrap()), "{}", p.name);
    }
    let gpu_bridge = &bridged.processes[8];
    assert!(gpu_bridge.ends_run && gpu_bridge.required);
    let args = gpu_bridge.args.join(" ");
    // Mutual TLS; the certificates come from the launcher (`--certs`, or a throw-away CA).
    assert_eq!(config.transport(), Some(launch::Transport::Tls));
    assert!(config.hosts.iter().all(|h| h.certificates.is_none()));
    assert_eq!(
        args,
        "--run {run} --host gpu --connect quic/127.0.0.1:7447 --send scene_task --send grasp_set \
         --send pose_batch --receive rgbd_frame --receive task_prompt --relay 3 --relay 4 --relay 5 \
         --peer arm:rgbd_frame,task_prompt:scene_task,grasp_set,pose_batch --end-with-peers"
    );
    let with_certs = config.with_certificates(|h| in_dir("certs".as_ref(), h)).with_bridges();
    let args = with_certs.processes[8].args.join(" ");
    assert!(
        args.contains("--tls-ca certs/ca.pem --tls-certificate certs/gpu.pem --tls-key certs/gpu.key"),
        "{args}"
    );
    let arm_bridge = &bridged.processes[7];
    assert!(!arm_bridge.ends_run && arm_bridge.required);
    assert!(!arm_bridge.args.contains(&"--end-with-peers".to_string()));
    // The one-host file is left as it is.
    assert_eq!(names(&one.with_bridges()), names(&one));
}

#[test]
fn hosts_are_checked_against_the_processes() {
    assert!(Config::parse(&format!("{HEAD}{}", two_hosts(TABLES)), "l.toml").is_ok());
    let e = err(&two_hosts(TABLES).replace("host = \"y\"", "host = \"z\""));
    assert!(e.contains("field `process[1].host`: unknown host `z`; the file's hosts: x, y"), "{e}");
    let e = err(&two_hosts(TABLES).replace("host = \"y\"", ""));
    assert!(
        e.contains("field `process[1]`: no `host`: with `[host.NAME]` tables every process names one"),
        "{e}"
    );
    let e = err(&(ok_graph("host = \"x\"")));
    assert!(e.contains("field `process[1].host`: host `x`, but the file has no `[host.NAME]` tables"), "{e}");
    let e = err(&two_hosts(
        &TABLES.replace("tcp/127.0.0.1:7447\"]\n[host.y]", "udp/127.0.0.1:7447\"]\n[host.y]"),
    ));
    assert!(
        e.contains(
            "field `host.x.listen[0]`: \"udp/127.0.0.1:7447\": a Zenoh endpoint here is quic/ADDRESS:PORT or tls/ADDRESS:PORT, \
             or tcp/ADDRESS:PORT on loopback"
        ),
        "{e}"
    );
    let e = err(&two_hosts(&TABLES.replace("connect = [\"tcp/127.0.0.1:7447\"]", "")));
    assert!(e.contains("field `host.y`: a host of several needs `listen` or `connect`"), "{e}");
    let e = err(&two_hosts(&TABLES.replace("[host.y]", "[host.way_too_long_name]"))
        .replace("\"y\"", "\"way_too_long_name\""));
    assert!(e.contains("a host name is 1-12 letters, digits or '-'"), "{e}");
    let e = err(&(two_hosts(TABLES) + &proc("c", "publishes = [\"outcome\"]\nhost = \"y\"")));
    assert!(
        e.contains("`outcome` is published on hosts x and y; a bridged topic has its publishers on one host"),
        "{e}"
    );
    let e = err(&(two_hosts(TABLES) + &proc("bridge-x", "host = \"x\"")));
    assert!(
        e.contains("field `process[2].name`: `bridge-x`: names `bridge-HOST` are the hosts' bridges'"),
        "{e}"
    );
}

#[test]
fn plain_tcp_is_for_loopback_only_and_a_graph_uses_one_kind_of_endpoint() {
    for loopback in ["127.0.0.1", "127.0.0.2", "localhost", "[::1]", "::1"] {
        assert!(launch::is_loopback(loopback), "{loopback}");
        let tables = TABLES.replace("127.0.0.1", loopback);
        let config = Config::parse(&format!("{HEAD}{}", two_hosts(&tables)), "l.toml");
        assert_eq!(config.expect(loopback).transport(), Some(launch::Transport::LoopbackTcp));
    }
    for remote in ["10.0.0.2", "0.0.0.0", "arm", "[::]"] {
        assert!(!launch::is_loopback(remote), "{remote}");
    }
    let e = err(&two_hosts(&TABLES.replace("127.0.0.1", "10.0.0.2")));
    assert!(
        e.contains("field `host.x.listen[0]`: \"tcp/10.0.0.2:7447\": plain tcp/ is for loopback only"),
        "{e}"
    );
    for scheme in ["quic/", "tls/"] {
        let remote = TABLES.replace("tcp/", scheme).replace("127.0.0.1", "10.0.0.2");
        let config = Config::parse(&format!("{HEAD}{}", two_hosts(&remote)), "l.toml").expect(scheme);
        assert_eq!(config.transport(), Some(launch::Transport::Tls), "{scheme}");
    }
    // Both authenticated: one graph may use both.
    let both = TABLES.replacen("tcp/", "quic/", 1).replacen("tcp/", "tls/", 1);
    assert!(Config::parse(&format!("{HEAD}{}", two_hosts(&both)), "l.toml").is_ok());
    let mixed = TABLES.replacen("tcp/", "tls/", 1);
    let e = err(&two_hosts(&mixed));
    assert!(
        e.contains("field `host.y.connect[0]`: \"tcp/127.0.0.1:7447\": the graph's endpoints are all authenticated (quic/, tls/) or all tcp/"),
        "{e}"
    );
}

#[test]
fn a_hosts_certificate_files_are_all_three_or_none_and_only_over_tls() {
    let tls = TABLES.replace("tcp/", "tls/");
    let files = "ca = \"c/ca.pem\"\ncertificate = \"c/x.pem\"\nkey = \"c/x.key\"\n";
    let with_files = tls.replace("[host.y]", &format!("{files}[host.y]"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("l.toml");
    std::fs::write(&path, format!("{HEAD}{}", two_hosts(&with_files))).unwrap();
    let config = Config::load(&path).unwrap();
    let x = config.host("x").unwrap().certificates.clone().expect("x names its files");
    assert_eq!(x, in_dir(&dir.path().join("c"), "x"), "relative to the launch file");
    assert_eq!(config.host("y").unwrap().certificates, None);
    let filled = config.with_certificates(|h| in_dir("d".as_ref(), h));
    assert_eq!(filled.host("x").unwrap().certificates, Some(x), "the launch file's own files win");
    assert_eq!(filled.host("y").unwrap().certificates, Some(in_dir("d".as_ref(), "y")));

    let partial = tls.replace("[host.y]", "certificate = \"c/x.pem\"\n[host.y]");
    let e = err(&two_hosts(&partial));
    assert!(e.contains("field `host.x`: names certificate of `ca`, `certificate` and `key`: a host's certificate files are given all three or none"), "{e}");
    let over_tcp = TABLES.replace("[host.y]", &format!("{files}[host.y]"));
    let e = err(&two_hosts(&over_tcp));
    assert!(e.contains("field `host.x`: certificate files are for quic/ and tls/ endpoints"), "{e}");
}

/// A host's files laid out as `reorient certs` writes them.
fn in_dir(dir: &std::path::Path, host: &str) -> launch::HostCertificates {
    launch::HostCertificates {
        ca: dir.join("ca.pem"),
        certificate: dir.join(format!("{host}.pem")),
        key: dir.join(format!("{host}.key")),
    }
}
