//! The Foxglove views: right channels, schemas and JSON contents.

use std::collections::HashMap;

use base64::Engine;
use base64::engine::general_purpose::STANDARD as BASE64;
use msgs::{FRAME_PIXELS, HEIGHTMAP_CELLS};
use record::{Recorder, RecorderOptions};
use serde_json::Value;

use crate::common;

/// The first JSON message of each view topic, with its schema name, from a one-episode run.
fn views() -> HashMap<String, (String, Value)> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut recorder = Recorder::create(&path, RecorderOptions::default()).expect("create");
    for m in common::episode(4, 3_000_000_123) {
        recorder.record(m).expect("record");
    }
    let counts = recorder.finish().expect("finish");
    // rgb, depth, tf; scene; heightmap, mask, tf; pick, place; poses; motion plan; the
    // observation's rgb; outcome.
    assert_eq!(counts.foxglove_messages, 13);

    let bytes = std::fs::read(&path).expect("file");
    let mut out = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.message_encoding != "json" {
            continue;
        }
        let schema = m.channel.schema.as_ref().expect("schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", m.channel.topic);
        let json_schema: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        assert_eq!(json_schema["title"], schema.name.as_str());
        let value: Value = serde_json::from_slice(&m.data).expect("message is JSON");
        let key = match m.channel.topic.as_str() {
            "/tf" => format!("/tf {}", value["child_frame_id"].as_str().expect("child")),
            t => t.to_string(),
        };
        out.entry(key).or_insert((schema.name.clone(), value));
    }
    out
}

fn bytes_of(v: &Value) -> Vec<u8> {
    BASE64.decode(v.as_str().expect("base64 string")).expect("valid base64")
}

#[test]
fn every_view_channel_carries_its_well_known_schema() {
    let views = views();
    let expected = [
        ("/camera/rgb", "foxglove.RawImage"),
        ("/camera/depth", "foxglove.RawImage"),
        ("/perception/heightmap", "foxglove.Grid"),
        ("/perception/mask", "foxglove.RawImage"),
        ("/grasps/pick", "foxglove.PointCloud"),
        ("/grasps/place", "foxglove.PointCloud"),
        ("/sampler/poses", "foxglove.PosesInFrame"),
        ("/outcome", "reorient.Outcome"),
        ("/robot/motion_plan", "reorient.MotionPlan"),
        ("/robot/observation/rgb", "foxglove.RawImage"),
        ("/tf camera", "foxglove.FrameTransform"),
        ("/tf object", "foxglove.FrameTransform"),
        ("/scene", "foxglove.SceneUpdate"),
    ];
    for (topic, schema) in expected {
        let (got, _) = views.get(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(got, schema, "{topic}");
    }
    assert_eq!(views.len(), expected.len());
}

#[test]
fn images_hold_the_frame_and_mask() {
    let views = views();
    let frame = common::frame(4, 3_000_000_123);
    let (_, rgb) = &views["/camera/rgb"];
    assert_eq!((rgb["width"].as_u64(), rgb["height"].as_u64()), (Some(320), Some(240)));
    assert_eq!(rgb["encoding"], "rgb8");
    assert_eq!(rgb["step"], 960);
    assert_eq!(rgb["timestamp"]["sec"], 3);
    assert_eq!(rgb["timestamp"]["nsec"], 123);
    assert!(bytes_of(&rgb["data"]) == frame.rgb.to_vec());

    let (_, depth) = &views["/camera/depth"];
    assert_eq!(depth["encoding"], "32FC1");
    let d = bytes_of(&depth["data"]);
    assert_eq!(d.len(), 4 * FRAME_PIXELS);
    assert_eq!(f32::from_le_bytes([d[4], d[5], d[6], d[7]]), frame.depth[1]);

    let (_, mask) = &views["/perception/mask"];
    assert_eq!(mask["encoding"], "mono8");
    let m = bytes_of(&mask["data"]);
    assert_eq!(m.len(), FRAME_PIXELS);
    assert!(m.iter().all(|&v| v == 0 || v == 255));
    assert_eq!((m[0], m[1], m[5]), (255, 0, 255));
}

#[test]
fn heightmap_grasps_poses_and_outcome_carry_their_fields() {
    let views = views();
    let (_, grid) = &views["/perception/heightmap"];
    assert_eq!(grid["column_count"], 128);
    assert_eq!(grid["frame_id"], "world");
    assert_eq!(grid["fields"][0]["type"], 7);
    let h = bytes_of(&grid["data"]);
    assert_eq!(h.len(), 4 * HEIGHTMAP_CELLS);
    assert_eq!(f32::from_le_bytes([h[4], h[5], h[6], h[7]]), 1e-3);

    let (_, pick) = &views["/grasps/pick"];
    assert_eq!(pick["frame_id"], "object");
    assert_eq!(pick["point_stride"], 24);
    assert_eq!(bytes_of(&pick["data"]).len(), 5 * 24);
    let (_, place) = &views["/grasps/place"];
    assert_eq!(bytes_of(&place["data"]).len(), 3 * 24);

    let (_, poses) = &views["/sampler/poses"];
    assert_eq!(poses["frame_id"], "world");
    let list = poses["poses"].as_array().expect("array");
    assert_eq!(list.len(), 10);
    assert!((list[1]["position"]["x"].as_f64().expect("x") - 0.41).abs() < 1e-6);
    assert!((list[1]["orientation"]["w"].as_f64().expect("w") - 0.8).abs() < 1e-6);

    let (_, outcome) = &views["/outcome"];
    assert_eq!(outcome["success"], true);
    assert_eq!(outcome["needs_reorientation"], false);
    assert_eq!(outcome["planning_ms"], 812.5);
    assert_eq!(outcome["reorientations"], 2);
    assert_eq!(outcome["episode"], 4);

    let (_, camera) = &views["/tf camera"];
    assert_eq!(camera["parent_frame_id"], "world");
    assert!((camera["translation"]["z"].as_f64().expect("z") - 1.2).abs() < 1e-6);
}
