//! The information boundary, held by the workspace's dependency graph: no crate on the robot's
//! side depends, directly or through another crate, on the scene's truth (`scene`), the
//! simulated world (`simworld`), or the world-side crates that publish or record the truth
//! (`replay`, `record`, `datagen`). A leak would need a dependency this test refuses.

use std::collections::{BTreeSet, HashMap};
use std::process::Command;

use serde_json::Value;

/// The robot: its processes and every library they are built from.
const ROBOT_SIDE: [&str; 17] = [
    "reorient-executor",
    "reorient-perception",
    "reorient-grasp",
    "reorient-sampler",
    "episode",
    "pipeline",
    "planner",
    "pose",
    "grasp",
    "models",
    "msgs",
    "vision",
    "robot",
    "world",
    "graph",
    "bus",
    "math",
];
/// What only the world side may read.
const TRUTH_SIDE: [&str; 5] = ["scene", "simworld", "replay", "record", "datagen"];

/// Normal and build dependencies, package name -> names (dev-dependencies are not linked into
/// the package).
fn dependency_graph() -> HashMap<String, Vec<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let host = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .arg("-vV")
        .output()
        .expect("rustc -vV");
    let host = String::from_utf8_lossy(&host.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_owned))
        .expect("rustc -vV names the host");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked", "--offline", "--filter-platform", &host])
        .arg("--manifest-path")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .output()
        .expect("cargo metadata");
    assert!(out.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&out.stderr));
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata's JSON");
    let name: HashMap<&str, &str> = meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| (p["id"].as_str().expect("id"), p["name"].as_str().expect("name")))
        .collect();
    meta["resolve"]["nodes"]
        .as_array()
        .expect("resolve.nodes")
        .iter()
        .map(|n| {
            let deps = n["deps"]
                .as_array()
                .expect("deps")
                .iter()
                .filter(|d| {
                    d["dep_kinds"]
                        .as_array()
                        .expect("dep_kinds")
                        .iter()
                        .any(|k| k["kind"].is_null() || k["kind"] == "build")
                })
                .map(|d| name[d["pkg"].as_str().expect("pkg")].to_string())
                .collect();
            (name[n["id"].as_str().expect("id")].to_string(), deps)
        })
        .collect()
}

/// Every package `root` is built from, itself excluded.
fn closure(graph: &HashMap<String, Vec<String>>, root: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![root.to_string()];
    while let Some(p) = todo.pop() {
        for d in graph.get(&p).unwrap_or_else(|| panic!("{p} is not in the workspace's graph")) {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn no_robot_side_crate_is_built_from_the_truth() {
    let graph = dependency_graph();
    for robot in ROBOT_SIDE {
        let reached: Vec<_> =
            closure(&graph, robot).into_iter().filter(|d| TRUTH_SIDE.contains(&d.as_str())).collect();
        assert!(reached.is_empty(), "{robot} is built from the truth side: {reached:?}");
    }
}

#[test]
fn the_world_side_is_where_the_truth_is() {
    // The check above looks at the right graph: the world's processes do reach the truth.
    let graph = dependency_graph();
    for (world, truth) in [
        ("reorient-world", "simworld"),
        ("reorient-camera-replay", "replay"),
        ("reorient-recorder", "record"),
        // An observer like the recorder: it draws the scene, from the same views.
        ("reorient-live", "record"),
    ] {
        let reached = closure(&graph, world);
        assert!(reached.contains(truth) && reached.contains("scene"), "{world}: {reached:?}");
    }
}
