//! The Foxglove views: right channels, schemas, encodings and contents.

use std::collections::HashMap;

use foxglove::schemas::{FrameTransform, Grid, PointCloud, PosesInFrame, RawImage};
use msgs::{FRAME_PIXELS, HEIGHTMAP_CELLS};
use prost::Message as _;
use record::{Recorder, RecorderOptions};
use serde_json::Value;

use crate::common;

/// One view message as recorded: its schema, message encoding and bytes.
struct Recorded {
    schema: RecordedSchema,
    encoding: String,
    data: Vec<u8>,
}

struct RecordedSchema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// The first message of each view topic (`/tf` by child frame), from a one-episode run.
fn views() -> HashMap<String, Recorded> {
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
        if m.channel.topic.starts_with("reorient/") {
            continue;
        }
        let schema = m.channel.schema.as_ref().expect("schema");
        let key = match m.channel.topic.as_str() {
            "/tf" => {
                let tf = FrameTransform::decode(&*m.data).expect("a FrameTransform");
                format!("/tf {}", tf.child_frame_id)
            }
            t => t.to_string(),
        };
        let schema = RecordedSchema {
            name: schema.name.clone(),
            encoding: schema.encoding.clone(),
            data: schema.data.to_vec(),
        };
        let recorded =
            Recorded { schema, encoding: m.channel.message_encoding.clone(), data: m.data.to_vec() };
        out.entry(key).or_insert(recorded);
    }
    out
}

#[test]
fn every_view_channel_carries_its_schema_from_the_sdk_or_ours() {
    let views = views();
    let expected = [
        ("/camera/rgb", "foxglove.RawImage", "protobuf"),
        ("/camera/depth", "foxglove.RawImage", "protobuf"),
        ("/perception/heightmap", "foxglove.Grid", "protobuf"),
        ("/perception/mask", "foxglove.RawImage", "protobuf"),
        ("/grasps/pick", "foxglove.PointCloud", "protobuf"),
        ("/grasps/place", "foxglove.PointCloud", "protobuf"),
        ("/sampler/poses", "foxglove.PosesInFrame", "protobuf"),
        ("/outcome", "reorient.Outcome", "json"),
        ("/robot/motion_plan", "reorient.MotionPlan", "json"),
        ("/robot/observation/rgb", "foxglove.RawImage", "protobuf"),
        ("/tf camera", "foxglove.FrameTransform", "protobuf"),
        ("/tf object", "foxglove.FrameTransform", "protobuf"),
        ("/scene", "foxglove.SceneUpdate", "protobuf"),
    ];
    for (topic, schema, encoding) in expected {
        let got = views.get(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(got.schema.name, schema, "{topic}");
        assert_eq!(got.encoding, encoding, "{topic}");
        match encoding {
            // The SDK's descriptor set, byte for byte.
            "protobuf" => {
                assert_eq!(got.schema.encoding, "protobuf", "{topic}");
                let sdk = match schema {
                    "foxglove.RawImage" => <RawImage as foxglove::Encode>::get_schema(),
                    "foxglove.Grid" => <Grid as foxglove::Encode>::get_schema(),
                    "foxglove.PointCloud" => <PointCloud as foxglove::Encode>::get_schema(),
                    "foxglove.PosesInFrame" => <PosesInFrame as foxglove::Encode>::get_schema(),
                    "foxglove.FrameTransform" => <FrameTransform as foxglove::Encode>::get_schema(),
                    _ => <foxglove::schemas::SceneUpdate as foxglove::Encode>::get_schema(),
                };
                assert_eq!(&*got.schema.data, &*sdk.expect("an SDK schema").data, "{topic}");
            }
            _ => {
                assert_eq!(got.schema.encoding, "jsonschema", "{topic}");
                let json_schema: Value = serde_json::from_slice(&got.schema.data).expect("schema is JSON");
                assert_eq!(json_schema["title"], schema);
            }
        }
    }
    assert_eq!(views.len(), expected.len());
}

#[test]
fn images_hold_the_frame_and_mask() {
    let views = views();
    let frame = common::frame(4, 3_000_000_123);
    let image = |topic: &str| RawImage::decode(views[topic].data.as_slice()).expect("a RawImage");
    let rgb = image("/camera/rgb");
    assert_eq!((rgb.width, rgb.height, rgb.step), (320, 240, 960));
    assert_eq!(rgb.encoding, "rgb8");
    let t: prost_types::Timestamp = rgb.timestamp.expect("a timestamp").into();
    assert_eq!((t.seconds, t.nanos), (3, 123));
    assert!(rgb.data[..] == frame.rgb[..]);

    let depth = image("/camera/depth");
    assert_eq!(depth.encoding, "32FC1");
    assert_eq!(depth.data.len(), 4 * FRAME_PIXELS);
    let d = &depth.data;
    assert_eq!(f32::from_le_bytes([d[4], d[5], d[6], d[7]]), frame.depth[1]);

    let mask = image("/perception/mask");
    assert_eq!(mask.encoding, "mono8");
    let m = &mask.data;
    assert_eq!(m.len(), FRAME_PIXELS);
    assert!(m.iter().all(|&v| v == 0 || v == 255));
    assert_eq!((m[0], m[1], m[5]), (255, 0, 255));
}

#[test]
fn heightmap_grasps_poses_and_outcome_carry_their_fields() {
    let views = views();
    let grid = Grid::decode(views["/perception/heightmap"].data.as_slice()).expect("a Grid");
    assert_eq!(grid.column_count, 128);
    assert_eq!(grid.frame_id, "world");
    assert_eq!(grid.fields[0].r#type, 7, "FLOAT32");
    let h = &grid.data;
    assert_eq!(h.len(), 4 * HEIGHTMAP_CELLS);
    assert_eq!(f32::from_le_bytes([h[4], h[5], h[6], h[7]]), 1e-3);

    let cloud = |topic: &str| PointCloud::decode(views[topic].data.as_slice()).expect("a PointCloud");
    let pick = cloud("/grasps/pick");
    assert_eq!(pick.frame_id, "object");
    assert_eq!(pick.point_stride, 24);
    assert_eq!(pick.data.len(), 5 * 24);
    assert_eq!(cloud("/grasps/place").data.len(), 3 * 24);

    let poses = PosesInFrame::decode(views["/sampler/poses"].data.as_slice()).expect("PosesInFrame");
    assert_eq!(poses.frame_id, "world");
    assert_eq!(poses.poses.len(), 10);
    let p = &poses.poses[1];
    assert!((p.position.as_ref().expect("position").x - 0.41).abs() < 1e-6);
    assert!((p.orientation.as_ref().expect("orientation").w - 0.8).abs() < 1e-6);

    let outcome: Value = serde_json::from_slice(&views["/outcome"].data).expect("json");
    assert_eq!(outcome["success"], true);
    assert_eq!(outcome["needs_reorientation"], false);
    assert_eq!(outcome["planning_ms"], 812.5);
    assert_eq!(outcome["reorientations"], 2);
    assert_eq!(outcome["episode"], 4);

    let camera = FrameTransform::decode(views["/tf camera"].data.as_slice()).expect("a FrameTransform");
    assert_eq!(camera.parent_frame_id, "world");
    assert!((camera.translation.expect("a translation").z - 1.2).abs() < 1e-6);
}
