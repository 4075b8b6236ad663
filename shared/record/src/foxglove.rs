//! Foxglove views of the lossless messages, so a recording opens in Foxglove with images, the
//! heightmap, grasps, poses and the scene drawn (the scene in [`crate::scene_view`]). Public as
//! [`crate::views`]: the recorder's MCAP writer and the live WebSocket view both take their
//! channels, schemas and bytes from here, so the two show the same thing.
//!
//! Every view whose Foxglove schema exists is that schema's message from the Foxglove SDK
//! (`foxglove::schemas`), protobuf-encoded, with the SDK's descriptor set as its schema: images
//! travel as their raw bytes, not as text. Our own messages (`reorient.Outcome`,
//! `reorient.MotionPlan`) are JSON with a JSON Schema written here, which every message meets: a
//! figure an episode did not reach is `null`, as the schema allows. Every view's timestamp is
//! the header's `capture_ns`: all of them describe the scene the camera saw then.

use std::borrow::Cow;

use foxglove::Encode;
use foxglove::bytes::Bytes;
use foxglove::schemas::packed_element_field::NumericType;
use foxglove::schemas::{
    FrameTransform, Grid, PackedElementField, PointCloud, Pose, PosesInFrame, Quaternion, RawImage,
    SceneUpdate, Timestamp, Vector2, Vector3,
};
use msgs::{FRAME_HEIGHT, FRAME_WIDTH, Header, MsgError, Topic};
use serde_json::{Value, json};

use crate::scene_view::SceneView;

/// The pile heightmap's geometry, a copy of `vision::HeightmapGrid::pile()` (a test checks it):
/// 128 x 128 cells of 4 mm centred on (0.5, 0.0), heights above the table top at z = 0.025.
const PILE_CENTER: [f64; 2] = [0.5, 0.0];
const PILE_CELLS: usize = 128;
const PILE_RESOLUTION: f64 = 0.004;
const PILE_BASE_Z: f64 = 0.025;

/// The message encoding of the SDK's schemas.
pub const PROTOBUF: &str = "protobuf";
/// The message encoding of our own schemas ([`SCHEMA_JSON`] their schemas').
pub const JSON: &str = "json";
/// The schema encoding of our own schemas: a JSON Schema.
pub const SCHEMA_JSON: &str = "jsonschema";

/// A view's schema as MCAP and Foxglove's WebSocket protocol declare it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ViewSchema {
    pub name: &'static str,
    /// `protobuf` (data: a serialized `FileDescriptorSet`) or `jsonschema` (data: JSON text).
    pub encoding: &'static str,
    pub data: Cow<'static, [u8]>,
}

/// One Foxglove channel: its topic, schema and encoding (the same in a recording and live).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    Rgb,
    Depth,
    Heightmap,
    Mask,
    Pick,
    Place,
    Poses,
    Outcome,
    Transforms,
    Scene,
    MotionPlan,
    ObservedRgb,
}

impl View {
    /// Every view, in declaration order.
    pub const ALL: [View; 12] = [
        View::Rgb,
        View::Depth,
        View::Heightmap,
        View::Mask,
        View::Pick,
        View::Place,
        View::Poses,
        View::Outcome,
        View::Transforms,
        View::Scene,
        View::MotionPlan,
        View::ObservedRgb,
    ];

    /// Position in [`View::ALL`] (declaration order).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The views `topic`'s messages give: [`Views::convert`] returns at most these (none for
    /// the task prompt and the world's executions, which the other views already show).
    pub fn of(topic: Topic) -> &'static [View] {
        match topic {
            Topic::RgbdFrame => &[View::Rgb, View::Depth, View::Transforms],
            Topic::SceneTask => &[View::Heightmap, View::Mask, View::Transforms],
            Topic::GraspSet => &[View::Pick, View::Place],
            Topic::PoseBatch => &[View::Poses],
            Topic::Outcome => &[View::Outcome],
            Topic::SceneTruth => &[View::Scene],
            Topic::MotionPlan => &[View::MotionPlan],
            Topic::Observation => &[View::ObservedRgb],
            Topic::TaskPrompt | Topic::Execution => &[],
        }
    }

    /// The channel's topic, e.g. `/camera/rgb`.
    pub fn topic(self) -> &'static str {
        match self {
            View::Rgb => "/camera/rgb",
            View::Depth => "/camera/depth",
            View::Heightmap => "/perception/heightmap",
            View::Mask => "/perception/mask",
            View::Pick => "/grasps/pick",
            View::Place => "/grasps/place",
            View::Poses => "/sampler/poses",
            View::Outcome => "/outcome",
            View::Transforms => "/tf",
            View::Scene => "/scene",
            View::MotionPlan => "/robot/motion_plan",
            View::ObservedRgb => "/robot/observation/rgb",
        }
    }

    /// The schema's name: a Foxglove schema (`foxglove.RawImage`) or our own
    /// (`reorient.Outcome`).
    pub fn schema_name(self) -> &'static str {
        match self {
            View::Rgb | View::Depth | View::Mask | View::ObservedRgb => "foxglove.RawImage",
            // A Grid rather than a 32FC1 image: Foxglove then draws the heightmap in 3-D where it
            // lies on the table, and the pose and cell size carry its metric scale.
            View::Heightmap => "foxglove.Grid",
            View::Pick | View::Place => "foxglove.PointCloud",
            View::Poses => "foxglove.PosesInFrame",
            View::Outcome => "reorient.Outcome",
            View::MotionPlan => "reorient.MotionPlan",
            View::Transforms => "foxglove.FrameTransform",
            View::Scene => "foxglove.SceneUpdate",
        }
    }

    /// The channel's message encoding: [`PROTOBUF`] for the SDK's schemas, [`JSON`] for ours.
    pub fn message_encoding(self) -> &'static str {
        match self {
            View::Outcome | View::MotionPlan => JSON,
            _ => PROTOBUF,
        }
    }

    /// The view's schema: the SDK's descriptor set of its type, or our JSON Schema.
    pub fn schema(self) -> ViewSchema {
        let sdk = match self {
            View::Rgb | View::Depth | View::Mask | View::ObservedRgb => RawImage::get_schema(),
            View::Heightmap => Grid::get_schema(),
            View::Pick | View::Place => PointCloud::get_schema(),
            View::Poses => PosesInFrame::get_schema(),
            View::Transforms => FrameTransform::get_schema(),
            View::Scene => SceneUpdate::get_schema(),
            View::Outcome | View::MotionPlan => {
                let data = self.json_schema().to_string().into_bytes();
                return ViewSchema {
                    name: self.schema_name(),
                    encoding: SCHEMA_JSON,
                    data: Cow::Owned(data),
                };
            }
        };
        // Every schema of the SDK's `schemas` module has its descriptor set (a test checks).
        let data = sdk.map(|s| s.data).unwrap_or_default();
        ViewSchema { name: self.schema_name(), encoding: PROTOBUF, data }
    }

    /// The JSON Schema of our own views' messages (`Value::Null` for the SDK's).
    pub(crate) fn json_schema(self) -> Value {
        let time = json!({"type": "object", "required": ["sec", "nsec"], "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
        let number = json!({"type": "number"});
        let figure = |what: &str| json!({"type": ["number", "null"], "description": format!("{what}; null when the episode did not reach it")});
        let string = json!({"type": "string"});
        let integer = json!({"type": "integer", "minimum": 0});
        let boolean = json!({"type": "boolean"});
        let (properties, required) = match self {
            View::Outcome => (
                json!({
                    "timestamp": time, "episode": integer, "needs_reorientation": boolean,
                    "reorient_success": boolean, "place_success": boolean, "success": boolean,
                    "candidates_tried": integer, "reorientations": integer,
                    "planning_ms": figure("planning time, ms"),
                    "auc": figure("area under the success curve of the ranked candidates"),
                    "facing_error_deg": figure("the placed object's facing error, degrees"),
                    "failure": {"type": "string", "description": "the failure's name, empty on success"}}),
                json!(["timestamp", "episode", "success", "failure"]),
            ),
            View::MotionPlan => (
                json!({
                    "timestamp": time, "episode": integer, "step": integer,
                    "request": {"enum": ["execute", "settle", "look", "judge", "finish", "unknown"]},
                    "segments": {"type": "array", "items": {"type": "object",
                        "required": ["kind", "joints"], "properties": {
                        "kind": {"enum": ["path", "suction_on", "suction_off", "unknown"]},
                        "joints": {"type": "array", "items": {"type": "array", "items": number,
                            "minItems": 7, "maxItems": 7}}}}},
                    "eye": {"type": "array", "items": number, "minItems": 3, "maxItems": 3},
                    "failure": string}),
                json!(["timestamp", "episode", "step", "request", "segments", "failure"]),
            ),
            _ => return Value::Null,
        };
        json!({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": self.schema_name(),
               "type": "object", "properties": properties, "required": required})
    }
}

/// Converts lossless messages to their views. It keeps state between messages: the `/scene`
/// view regenerates each scene truth's scene, and keeps the last one for the next truth of the
/// same scene.
#[derive(Default)]
pub struct Views {
    scenes: SceneView,
}

impl Views {
    pub fn new() -> Views {
        Views::default()
    }

    /// Every view of one lossless message of `topic` (exactly `msgs::bytes_of` of it), as
    /// (view, encoded message) in [`View::of`] order; none for topics without a view.
    ///
    /// # Errors
    ///
    /// The bytes are not a whole message of `topic` in this build's schema version.
    pub fn convert(&mut self, topic: Topic, data: &[u8]) -> Result<Vec<(View, Vec<u8>)>, MsgError> {
        self.convert_wanted(topic, data, |_| true)
    }

    /// As [`Views::convert`], but builds only the views `wanted` accepts: a view nobody
    /// watches costs no conversion.
    ///
    /// # Errors
    ///
    /// The bytes are not a whole message of `topic` in this build's schema version (checked
    /// for every topic with views, even when none of them is wanted).
    pub fn convert_wanted(
        &mut self,
        topic: Topic,
        data: &[u8],
        wanted: impl Fn(View) -> bool,
    ) -> Result<Vec<(View, Vec<u8>)>, MsgError> {
        let mut out = Out { wanted: &wanted, views: Vec::new() };
        match topic {
            Topic::RgbdFrame => {
                let f = msgs::from_bytes::<msgs::RgbdFrame>(data)?;
                let t = timestamp(&f.header);
                out.add(View::Rgb, || image(t, "rgb8", 3, Bytes::copy_from_slice(&f.rgb)));
                out.add(View::Depth, || {
                    let depth: Vec<u8> = f.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
                    image(t, "32FC1", 4, depth.into())
                });
                out.add(View::Transforms, || transform(t, "camera", &f.camera_pose));
            }
            Topic::SceneTask => {
                let s = msgs::from_bytes::<msgs::SceneTask>(data)?;
                let t = timestamp(&s.header);
                out.add(View::Heightmap, || encode(&heightmap(t, &s.heightmap)));
                out.add(View::Mask, || {
                    let mask: Vec<u8> = s.mask.iter().map(|&m| if m == 0 { 0 } else { 255 }).collect();
                    image(t, "mono8", 1, mask.into())
                });
                if s.target_class >= 0 {
                    // The frame the grasp sets are expressed in: the target's estimated pile pose.
                    out.add(View::Transforms, || transform(t, "object", &s.object_pose));
                }
            }
            Topic::GraspSet => {
                let g = msgs::from_bytes::<msgs::GraspSet>(data)?;
                let t = timestamp(&g.header);
                out.add(View::Pick, || encode(&grasp_cloud(t, g.picks())));
                out.add(View::Place, || encode(&grasp_cloud(t, g.places())));
            }
            Topic::PoseBatch => {
                let b = msgs::from_bytes::<msgs::PoseBatch>(data)?;
                out.add(View::Poses, || {
                    encode(&PosesInFrame {
                        timestamp: Some(timestamp(&b.header)),
                        frame_id: "world".into(),
                        poses: b.poses().iter().map(pose).collect(),
                    })
                });
            }
            Topic::Outcome => {
                let o = msgs::from_bytes::<msgs::Outcome>(data)?;
                out.add(View::Outcome, || outcome(&o));
            }
            Topic::SceneTruth => {
                let truth = msgs::from_bytes::<msgs::SceneTruth>(data)?;
                out.add(View::Scene, || encode(&self.scenes.update(&truth)));
            }
            Topic::MotionPlan => {
                let m = msgs::from_bytes::<msgs::MotionPlan>(data)?;
                out.add(View::MotionPlan, || motion_plan(&m));
            }
            Topic::Observation => {
                let f = msgs::from_bytes::<msgs::Observation>(data)?;
                out.add(View::ObservedRgb, || {
                    image(timestamp(&f.header), "rgb8", 3, Bytes::copy_from_slice(&f.rgb))
                });
            }
            // The prompt is in the scene's label; the world's answers are in the motion plan's
            // steps and the outcome.
            Topic::TaskPrompt | Topic::Execution => {}
        }
        Ok(out.views)
    }
}

/// The views of one message being built, only those wanted.
struct Out<'a> {
    wanted: &'a dyn Fn(View) -> bool,
    views: Vec<(View, Vec<u8>)>,
}

impl Out<'_> {
    fn add(&mut self, view: View, make: impl FnOnce() -> Vec<u8>) {
        if (self.wanted)(view) {
            self.views.push((view, make()));
        }
    }
}

/// A message of the SDK's schemas in its protobuf encoding (into a `Vec`, which cannot run out
/// of room: prost's only encode error).
pub(crate) fn encode(m: &impl prost::Message) -> Vec<u8> {
    m.encode_to_vec()
}

/// `x` as JSON, `null` when it is not a number (NaN marks a figure never measured).
fn figure(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// An outcome as JSON of `reorient.Outcome`.
fn outcome(o: &msgs::Outcome) -> Vec<u8> {
    json!({
        "timestamp": time_json(&o.header), "episode": o.header.episode,
        "needs_reorientation": o.needs_reorientation != 0,
        "reorient_success": o.reorient_success != 0,
        "place_success": o.place_success != 0,
        "success": o.success != 0, "candidates_tried": o.candidates_tried,
        "reorientations": o.reorientations, "planning_ms": figure(o.planning_ms),
        "auc": figure(f64::from(o.auc)), "facing_error_deg": figure(f64::from(o.facing_error_deg)),
        // Lossy: a view must not fail the recording over one bad byte in a reason.
        "failure": o.failure.lossy(),
    })
    .to_string()
    .into_bytes()
}

/// A motion plan as JSON: each segment with its kind and, for a path, its joint waypoints
/// (Foxglove's Plot panel draws them against the waypoint index).
fn motion_plan(m: &msgs::MotionPlan) -> Vec<u8> {
    let request = match m.request {
        msgs::request::EXECUTE => "execute",
        msgs::request::SETTLE => "settle",
        msgs::request::LOOK => "look",
        msgs::request::JUDGE => "judge",
        msgs::request::FINISH => "finish",
        _ => "unknown",
    };
    let waypoints = m.waypoints();
    let segments: Vec<Value> = m
        .segments()
        .iter()
        .map(|&[kind, first, count]| {
            let (first, count) = (first as usize, count as usize);
            let joints = waypoints.get(first..first.saturating_add(count)).unwrap_or(&[]);
            let kind = match kind {
                msgs::segment::PATH => "path",
                msgs::segment::SUCTION_ON => "suction_on",
                msgs::segment::SUCTION_OFF => "suction_off",
                _ => "unknown",
            };
            json!({"kind": kind, "joints": joints})
        })
        .collect();
    json!({
        "timestamp": time_json(&m.header), "episode": m.header.episode, "step": m.step,
        "request": request, "segments": segments, "eye": m.eye,
        "failure": m.failure.lossy(),
    })
    .to_string()
    .into_bytes()
}

/// The header's capture time as a Foxglove timestamp (the graph's monotonic clock, whose
/// seconds fit the u32 for 136 years of uptime).
pub(crate) fn timestamp(h: &Header) -> Timestamp {
    let sec = u32::try_from(h.capture_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (h.capture_ns % 1_000_000_000) as u32)
}

/// The header's capture time as JSON `{sec, nsec}`, for our own schemas.
fn time_json(h: &Header) -> Value {
    json!({"sec": h.capture_ns / 1_000_000_000, "nsec": h.capture_ns % 1_000_000_000})
}

/// A camera-sized RawImage of `channel_bytes` per pixel.
fn image(t: Timestamp, encoding: &str, channel_bytes: u32, data: Bytes) -> Vec<u8> {
    encode(&RawImage {
        timestamp: Some(t),
        frame_id: "camera".into(),
        width: FRAME_WIDTH as u32,
        height: FRAME_HEIGHT as u32,
        encoding: encoding.into(),
        step: FRAME_WIDTH as u32 * channel_bytes,
        data,
    })
}

/// `x y z qx qy qz qw` as a Foxglove Pose.
pub(crate) fn pose(p: &[f32; 7]) -> Pose {
    let [x, y, z, qx, qy, qz, qw] = p.map(f64::from);
    Pose { position: Some(Vector3 { x, y, z }), orientation: Some(Quaternion { x: qx, y: qy, z: qz, w: qw }) }
}

fn transform(t: Timestamp, child: &str, p: &[f32; 7]) -> Vec<u8> {
    let Pose { position, orientation } = pose(p);
    encode(&FrameTransform {
        timestamp: Some(t),
        parent_frame_id: "world".into(),
        child_frame_id: child.into(),
        translation: position,
        rotation: orientation,
    })
}

/// f32 fields of a packed element, named in order.
fn float32_fields(names: &[&str]) -> Vec<PackedElementField> {
    names
        .iter()
        .zip(0u32..)
        .map(|(name, i)| PackedElementField {
            name: (*name).into(),
            offset: 4 * i,
            r#type: NumericType::Float32 as i32,
        })
        .collect()
}

/// The heightmap as a Grid. Rows run along world -x and columns along world -y from the far
/// left corner (see `vision::heightmap`), while a Grid's columns run along its pose's +x and
/// rows along +y: the pose is that corner, rotated half a turn about (1, -1, 0)/sqrt 2, which
/// maps grid x to world -y and grid y to world -x.
fn heightmap(t: Timestamp, heights: &[f32]) -> Grid {
    let half = 0.5 * PILE_CELLS as f64 * PILE_RESOLUTION;
    let (x_max, y_max) = (PILE_CENTER[0] + half, PILE_CENTER[1] + half);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let data: Vec<u8> = heights.iter().flat_map(|h| h.to_le_bytes()).collect();
    Grid {
        timestamp: Some(t),
        frame_id: "world".into(),
        pose: Some(Pose {
            position: Some(Vector3 { x: x_max, y: y_max, z: PILE_BASE_Z }),
            orientation: Some(Quaternion { x: s, y: -s, z: 0.0, w: 0.0 }),
        }),
        column_count: PILE_CELLS as u32,
        cell_size: Some(Vector2 { x: PILE_RESOLUTION, y: PILE_RESOLUTION }),
        row_stride: PILE_CELLS as u32 * 4,
        cell_stride: 4,
        fields: float32_fields(&["height"]),
        data: data.into(),
    }
}

/// Grasp points (xyz, outward normal xyz) as a PointCloud in the object frame.
fn grasp_cloud(t: Timestamp, grasps: &[[f32; 6]]) -> PointCloud {
    let data: Vec<u8> = grasps.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    PointCloud {
        timestamp: Some(t),
        frame_id: "object".into(),
        pose: Some(pose(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])),
        point_stride: 24,
        fields: float32_fields(&["x", "y", "z", "normal_x", "normal_y", "normal_z"]),
        data: data.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    #[test]
    fn pile_geometry_is_visions() {
        let g = vision::HeightmapGrid::pile();
        assert_eq!((g.rows, g.cols), (PILE_CELLS, PILE_CELLS));
        assert_eq!([g.center[0] as f64, g.center[1] as f64], PILE_CENTER);
        assert_eq!(g.resolution as f64, PILE_RESOLUTION as f32 as f64);
        assert_eq!(g.base_z as f64, PILE_BASE_Z as f32 as f64);
    }

    /// `q` (x, y, z, w) applied to `v`: v + 2w (u x v) + 2 u x (u x v).
    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let u = [q[0], q[1], q[2]];
        let t = cross(u, v);
        let tt = cross(u, t);
        [0, 1, 2].map(|i| v[i] + 2.0 * q[3] * t[i] + 2.0 * tt[i])
    }

    #[test]
    fn grid_cells_land_on_the_heightmap_cells() {
        // Invariant: the Grid's cell (row, col) centre is vision's cell_center(row, col).
        let msg = encode(&heightmap(Timestamp::new(0, 0), &[0.0; msgs::HEIGHTMAP_CELLS]));
        let grid = Grid::decode(msg.as_slice()).expect("a Grid");
        let pose = grid.pose.expect("a pose");
        let (p, o) = (pose.position.expect("a position"), pose.orientation.expect("an orientation"));
        let q = [o.x, o.y, o.z, o.w];
        let g = vision::HeightmapGrid::pile();
        for (row, col) in [(0, 0), (0, 127), (127, 0), (40, 90)] {
            let local = [(col as f64 + 0.5) * PILE_RESOLUTION, (row as f64 + 0.5) * PILE_RESOLUTION, 0.0];
            let w = rotate(q, local);
            let [cx, cy] = g.cell_center(row, col);
            assert!((p.x + w[0] - cx as f64).abs() < 1e-5, "row {row} col {col}");
            assert!((p.y + w[1] - cy as f64).abs() < 1e-5, "row {row} col {col}");
            assert!((p.z + w[2] - g.base_z as f64).abs() < 1e-6);
        }
        assert_eq!(grid.data.len(), msgs::HEIGHTMAP_CELLS * 4);
        assert_eq!(grid.fields[0].r#type, NumericType::Float32 as i32);
    }

    /// A zeroed message of `topic`, with its header's topic set.
    fn zeroed_bytes(topic: Topic) -> Vec<u8> {
        let mut data = vec![0u8; msgs::size_of_topic(topic)];
        let header = Header::new(topic, 3, 0, 7, 2_000_000_001);
        let bytes = msgs::bytes_of(&header);
        data[..bytes.len()].copy_from_slice(bytes);
        data
    }

    /// The timestamp of a view's message, decoded in its own encoding (a SceneUpdate's is its
    /// deletion's).
    fn stamp_of(view: View, data: &[u8]) -> (u64, u64) {
        let t = |t: Option<Timestamp>| {
            let t: prost_types::Timestamp = t.expect("a timestamp").into();
            (t.seconds as u64, t.nanos as u64)
        };
        match view {
            View::Rgb | View::Depth | View::Mask | View::ObservedRgb => {
                t(RawImage::decode(data).expect("a RawImage").timestamp)
            }
            View::Heightmap => t(Grid::decode(data).expect("a Grid").timestamp),
            View::Pick | View::Place => t(PointCloud::decode(data).expect("a PointCloud").timestamp),
            View::Poses => t(PosesInFrame::decode(data).expect("PosesInFrame").timestamp),
            View::Transforms => t(FrameTransform::decode(data).expect("a FrameTransform").timestamp),
            View::Scene => t(SceneUpdate::decode(data).expect("a SceneUpdate").deletions[0].timestamp),
            View::Outcome | View::MotionPlan => {
                let json: Value = serde_json::from_slice(data).expect("json");
                (
                    json["timestamp"]["sec"].as_u64().expect("sec"),
                    json["timestamp"]["nsec"].as_u64().expect("nsec"),
                )
            }
        }
    }

    #[test]
    fn conversions_give_the_views_of_their_topic_and_only_the_wanted_ones() {
        let mut views = Views::new();
        let mut seen = std::collections::BTreeSet::new();
        for topic in Topic::ALL {
            let data = zeroed_bytes(topic);
            let all = views.convert(topic, &data).expect("a whole message");
            let of = View::of(topic);
            for (view, bytes) in &all {
                assert!(of.contains(view), "{topic:?} gave {view:?}, not in View::of");
                assert_eq!(stamp_of(*view, bytes), (2, 1), "{view:?}");
                seen.insert(view.index());
            }
            // Only the wanted views are built, each the same bytes as unfiltered.
            for wanted in of {
                let some = views.convert_wanted(topic, &data, |v| v == *wanted).expect("whole");
                let expected: Vec<_> = all.iter().filter(|(v, _)| v == wanted).cloned().collect();
                assert_eq!(some, expected, "{wanted:?}");
            }
            assert!(views.convert_wanted(topic, &data, |_| false).expect("whole").is_empty());
        }
        // A zeroed scene task has target class 0, so its object transform is there too: every
        // view but none is reached.
        assert_eq!(seen.len(), View::ALL.len());
        let short = views.convert(Topic::RgbdFrame, &[0u8; 8]);
        assert!(short.is_err(), "a short frame converts");
    }

    #[test]
    fn an_image_is_its_pixels_not_their_text() {
        let mut frame = msgs::zeroed::<msgs::RgbdFrame>();
        frame.header = Header::new(Topic::RgbdFrame, 0, 0, 7, 1);
        frame.rgb[5] = 200;
        let views = Views::new().convert(Topic::RgbdFrame, msgs::bytes_of(&*frame)).expect("a frame");
        let (_, rgb) = views.iter().find(|(v, _)| *v == View::Rgb).expect("the rgb view");
        let image = RawImage::decode(rgb.as_slice()).expect("a RawImage");
        assert_eq!((image.width, image.height, image.step), (320, 240, 960));
        assert_eq!(image.encoding, "rgb8");
        assert_eq!(&image.data[..], &frame.rgb[..]);
        // The pixels and a header of a few dozen bytes, where base64 JSON took 4/3 of them.
        assert!(rgb.len() < frame.rgb.len() + 64, "{} bytes", rgb.len());
    }

    #[test]
    fn a_failed_outcome_meets_its_schema_with_null_figures() {
        let mut o = msgs::zeroed::<msgs::Outcome>();
        o.header = Header::new(Topic::Outcome, 4, 0, 7, 1);
        (o.auc, o.facing_error_deg, o.planning_ms) = (f32::NAN, f32::NAN, 12.5);
        let views = Views::new().convert(Topic::Outcome, msgs::bytes_of(&*o)).expect("an outcome");
        let json: Value = serde_json::from_slice(&views[0].1).expect("json");
        assert_eq!((&json["auc"], &json["facing_error_deg"]), (&Value::Null, &Value::Null));
        assert_eq!(json["planning_ms"], 12.5);
        let schema = View::Outcome.json_schema();
        for field in ["auc", "facing_error_deg", "planning_ms"] {
            assert_eq!(schema["properties"][field]["type"], json!(["number", "null"]), "{field}");
        }
        for field in schema["required"].as_array().expect("required") {
            assert!(json.get(field.as_str().expect("a name")).is_some(), "{field} missing");
        }
    }

    #[test]
    fn every_view_has_its_schema_named_and_encoded() {
        for (i, v) in View::ALL.into_iter().enumerate() {
            assert_eq!(v.index(), i);
            let schema = v.schema();
            assert_eq!(schema.name, v.schema_name());
            assert!(!schema.data.is_empty(), "{v:?} has no schema data");
            match v.message_encoding() {
                PROTOBUF => {
                    assert_eq!(schema.encoding, PROTOBUF);
                    // The descriptor set names the message type the channel carries.
                    let set =
                        prost_types::FileDescriptorSet::decode(&*schema.data).expect("a descriptor set");
                    let (package, name) = v.schema_name().split_once('.').expect("package.Name");
                    assert!(
                        set.file.iter().any(
                            |f| f.package() == package && f.message_type.iter().any(|m| m.name() == name)
                        ),
                        "{v:?}: {name} not in its descriptor set"
                    );
                }
                JSON => {
                    assert_eq!(schema.encoding, SCHEMA_JSON);
                    let json: Value = serde_json::from_slice(&schema.data).expect("a JSON Schema");
                    assert_eq!(json["title"], v.schema_name());
                }
                other => panic!("{v:?}: encoding {other}"),
            }
            assert!(v.topic().starts_with('/'));
        }
    }
}
