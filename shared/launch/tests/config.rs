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
