//! Foxglove views of the lossless messages: JSON messages of Foxglove's well-known schemas, so
//! a recording opens in Foxglove with images, the heightmap, grasps, poses and the scene drawn
//! (the scene in [`crate::scene_view`]). Public as [`crate::views`]: the recorder's MCAP writer
//! and the live WebSocket view both take their channels and bytes from here, so the two show
//! the same thing.
//!
//! Foxglove's JSON encoding: bytes fields are base64 strings, times are `{sec, nsec}`, numeric
//! field types use its `NumericType` numbers (7 = FLOAT32). The JSON Schemas below are written
//! here, minimal (only the fields we fill) but true to Foxglove's definitions. Every view's
//! timestamp is the header's `capture_ns`: all of them describe the scene the camera saw then.

use base64::Engine;
use base64::engine::general_purpose::STANDARD as BASE64;
use msgs::{FRAME_HEIGHT, FRAME_WIDTH, Header, MsgError, Topic};
use serde_json::{Value, json};

use crate::scene_view::{self, SceneView};

/// The pile heightmap's geometry, a copy of `vision::HeightmapGrid::pile()` (a test checks it):
/// 128 x 128 cells of 4 mm centred on (0.5, 0.0), heights above the table top at z = 0.025.
const PILE_CENTER: [f64; 2] = [0.5, 0.0];
const PILE_CELLS: usize = 128;
const PILE_RESOLUTION: f64 = 0.004;
const PILE_BASE_Z: f64 = 0.025;

/// Foxglove's `NumericType` for f32 fields.
const FLOAT32: u32 = 7;

/// The message encoding of every view channel (the lossless channels' is
/// [`crate::MESSAGE_ENCODING`]).
pub const MESSAGE_ENCODING: &str = "json";
/// The encoding of every view channel's schema: [`View::schema`] is a JSON Schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// One Foxglove channel: its topic, schema name and schema (the same in a recording and live).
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

    /// The schema's name: a Foxglove well-known schema (`foxglove.RawImage`) or our own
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

    /// The schema's data ([`SCHEMA_ENCODING`]): the JSON Schema of the view's messages as text.
    pub fn schema(self) -> String {
        self.json_schema().to_string()
    }

    /// The JSON Schema of the view's messages.
    pub(crate) fn json_schema(self) -> Value {
        let time = json!({"type": "object", "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
        let number = json!({"type": "number"});
        let vector3 = json!({"type": "object", "properties": {"x": number, "y": number, "z": number}});
        let quaternion = json!({"type": "object",
            "properties": {"x": number, "y": number, "z": number, "w": number}});
        let pose = json!({"type": "object", "properties": {"position": vector3, "orientation": quaternion}});
        let bytes = json!({"type": "string", "contentEncoding": "base64"});
        let fields = json!({"type": "array", "items": {"type": "object", "properties": {
            "name": {"type": "string"},
            "offset": {"type": "integer", "minimum": 0},
            "type": {"type": "integer", "description": "foxglove.NumericType (7 = FLOAT32)"}}}});
        let string = json!({"type": "string"});
        let integer = json!({"type": "integer", "minimum": 0});
        let properties = match self {
            View::Rgb | View::Depth | View::Mask | View::ObservedRgb => json!({
                "timestamp": time, "frame_id": string, "width": integer, "height": integer,
                "encoding": string, "step": integer, "data": bytes}),
            View::Heightmap => json!({
                "timestamp": time, "frame_id": string, "pose": pose, "column_count": integer,
                "cell_size": {"type": "object", "properties": {"x": number, "y": number}},
                "row_stride": integer, "cell_stride": integer, "fields": fields, "data": bytes}),
            View::Pick | View::Place => json!({
                "timestamp": time, "frame_id": string, "pose": pose, "point_stride": integer,
                "fields": fields, "data": bytes}),
            View::Poses => json!({
                "timestamp": time, "frame_id": string, "poses": {"type": "array", "items": pose}}),
            View::Transforms => json!({
                "timestamp": time, "parent_frame_id": string, "child_frame_id": string,
                "translation": vector3, "rotation": quaternion}),
            View::Outcome => json!({
                "timestamp": time, "episode": integer,
                "needs_reorientation": {"type": "boolean"}, "reorient_success": {"type": "boolean"},
                "place_success": {"type": "boolean"}, "success": {"type": "boolean"},
                "candidates_tried": integer, "reorientations": integer, "planning_ms": number,
                "auc": number, "facing_error_deg": number, "failure": string}),
            View::Scene => scene_view::schema_properties(&time, &pose, &vector3),
            View::MotionPlan => json!({
                "timestamp": time, "episode": integer, "step": integer, "request": string,
                "segments": {"type": "array", "items": {"type": "object", "properties": {
                    "kind": string,
                    "joints": {"type": "array", "items": {"type": "array", "items": number}}}}},
                "eye": {"type": "array", "items": number}, "failure": string}),
        };
        json!({"title": self.schema_name(), "type": "object", "properties": properties})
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
    /// (view, JSON message) in [`View::of`] order; none for topics without a view.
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
                let t = time(&f.header);
                out.add(View::Rgb, || image(&t, "rgb8", 3, &f.rgb));
                out.add(View::Depth, || {
                    let depth: Vec<u8> = f.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
                    image(&t, "32FC1", 4, &depth)
                });
                out.add(View::Transforms, || transform(&t, "camera", &f.camera_pose));
            }
            Topic::SceneTask => {
                let s = msgs::from_bytes::<msgs::SceneTask>(data)?;
                let t = time(&s.header);
                out.add(View::Heightmap, || heightmap(&t, &s.heightmap));
                out.add(View::Mask, || {
                    let mask: Vec<u8> = s.mask.iter().map(|&m| if m == 0 { 0 } else { 255 }).collect();
                    image(&t, "mono8", 1, &mask)
                });
                if s.target_class >= 0 {
                    // The frame the grasp sets are expressed in: the target's estimated pile pose.
                    out.add(View::Transforms, || transform(&t, "object", &s.object_pose));
                }
            }
            Topic::GraspSet => {
                let g = msgs::from_bytes::<msgs::GraspSet>(data)?;
                let t = time(&g.header);
                out.add(View::Pick, || grasp_cloud(&t, g.picks()));
                out.add(View::Place, || grasp_cloud(&t, g.places()));
            }
            Topic::PoseBatch => {
                let b = msgs::from_bytes::<msgs::PoseBatch>(data)?;
                out.add(View::Poses, || {
                    let poses: Vec<Value> = b.poses().iter().map(pose).collect();
                    json!({"timestamp": time(&b.header), "frame_id": "world", "poses": poses})
                        .to_string()
                        .into_bytes()
                });
            }
            Topic::Outcome => {
                let o = msgs::from_bytes::<msgs::Outcome>(data)?;
                out.add(View::Outcome, || {
                    json!({
                        "timestamp": time(&o.header), "episode": o.header.episode,
                        "needs_reorientation": o.needs_reorientation != 0,
                        "reorient_success": o.reorient_success != 0,
                        "place_success": o.place_success != 0,
                        "success": o.success != 0, "candidates_tried": o.candidates_tried,
                        "reorientations": o.reorientations, "planning_ms": o.planning_ms,
                        "auc": o.auc, "facing_error_deg": o.facing_error_deg,
                        // Lossy: a view must not fail the recording over one bad byte in a reason.
                        "failure": o.failure.lossy(),
                    })
                    .to_string()
                    .into_bytes()
                });
            }
            Topic::SceneTruth => {
                let truth = msgs::from_bytes::<msgs::SceneTruth>(data)?;
                out.add(View::Scene, || self.scenes.update(&truth));
            }
            Topic::MotionPlan => {
                let m = msgs::from_bytes::<msgs::MotionPlan>(data)?;
                out.add(View::MotionPlan, || motion_plan(&m));
            }
            Topic::Observation => {
                let f = msgs::from_bytes::<msgs::Observation>(data)?;
                out.add(View::ObservedRgb, || image(&time(&f.header), "rgb8", 3, &f.rgb));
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
        "timestamp": time(&m.header), "episode": m.header.episode, "step": m.step,
        "request": request, "segments": segments, "eye": m.eye,
        "failure": m.failure.lossy(),
    })
    .to_string()
    .into_bytes()
}

pub(crate) fn time(h: &Header) -> Value {
    json!({"sec": h.capture_ns / 1_000_000_000, "nsec": h.capture_ns % 1_000_000_000})
}

/// A camera-sized RawImage of `channel_bytes` per pixel.
fn image(t: &Value, encoding: &str, channel_bytes: usize, data: &[u8]) -> Vec<u8> {
    json!({
        "timestamp": t, "frame_id": "camera", "width": FRAME_WIDTH, "height": FRAME_HEIGHT,
        "encoding": encoding, "step": FRAME_WIDTH * channel_bytes, "data": BASE64.encode(data),
    })
    .to_string()
    .into_bytes()
}

/// `x y z qx qy qz qw` as a Foxglove Pose.
pub(crate) fn pose(p: &[f32; 7]) -> Value {
    json!({"position": {"x": p[0], "y": p[1], "z": p[2]},
           "orientation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}})
}

fn transform(t: &Value, child: &str, p: &[f32; 7]) -> Vec<u8> {
    json!({"timestamp": t, "parent_frame_id": "world", "child_frame_id": child,
           "translation": {"x": p[0], "y": p[1], "z": p[2]},
           "rotation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}})
    .to_string()
    .into_bytes()
}

/// The heightmap as a Grid. Rows run along world -x and columns along world -y from the far
/// left corner (see `vision::heightmap`), while a Grid's columns run along its pose's +x and
/// rows along +y: the pose is that corner, rotated half a turn about (1, -1, 0)/sqrt 2, which
/// maps grid x to world -y and grid y to world -x.
fn heightmap(t: &Value, heights: &[f32]) -> Vec<u8> {
    let half = 0.5 * PILE_CELLS as f64 * PILE_RESOLUTION;
    let (x_max, y_max) = (PILE_CENTER[0] + half, PILE_CENTER[1] + half);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let data: Vec<u8> = heights.iter().flat_map(|h| h.to_le_bytes()).collect();
    json!({
        "timestamp": t, "frame_id": "world",
        "pose": {"position": {"x": x_max, "y": y_max, "z": PILE_BASE_Z},
                 "orientation": {"x": s, "y": -s, "z": 0.0, "w": 0.0}},
        "column_count": PILE_CELLS, "cell_size": {"x": PILE_RESOLUTION, "y": PILE_RESOLUTION},
        "row_stride": PILE_CELLS * 4, "cell_stride": 4,
        "fields": [{"name": "height", "offset": 0, "type": FLOAT32}],
        "data": BASE64.encode(data),
    })
    .to_string()
    .into_bytes()
}

/// Grasp points (xyz, outward normal xyz) as a PointCloud in the object frame.
fn grasp_cloud(t: &Value, grasps: &[[f32; 6]]) -> Vec<u8> {
    let data: Vec<u8> = grasps.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    let names = ["x", "y", "z", "normal_x", "normal_y", "normal_z"];
    let fields: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(i, name)| json!({"name": name, "offset": 4 * i, "type": FLOAT32}))
        .collect();
    json!({
        "timestamp": t, "frame_id": "object",
        "pose": pose(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
        "point_stride": 24, "fields": fields, "data": BASE64.encode(data),
    })
    .to_string()
    .into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let msg = heightmap(&json!({"sec": 0, "nsec": 0}), &[0.0; msgs::HEIGHTMAP_CELLS]);
        let grid: Value = serde_json::from_slice(&msg).expect("json");
        let (p, o) = (&grid["pose"]["position"], &grid["pose"]["orientation"]);
        let f = |v: &Value| v.as_f64().expect("number");
        let q = [f(&o["x"]), f(&o["y"]), f(&o["z"]), f(&o["w"])];
        let g = vision::HeightmapGrid::pile();
        for (row, col) in [(0, 0), (0, 127), (127, 0), (40, 90)] {
            let local = [(col as f64 + 0.5) * PILE_RESOLUTION, (row as f64 + 0.5) * PILE_RESOLUTION, 0.0];
            let w = rotate(q, local);
            let [cx, cy] = g.cell_center(row, col);
            assert!((f(&p["x"]) + w[0] - cx as f64).abs() < 1e-5, "row {row} col {col}");
            assert!((f(&p["y"]) + w[1] - cy as f64).abs() < 1e-5, "row {row} col {col}");
            assert!((f(&p["z"]) + w[2] - g.base_z as f64).abs() < 1e-6);
        }
    }

    /// A zeroed message of `topic`, with its header's topic set.
    fn zeroed_bytes(topic: Topic) -> Vec<u8> {
        let mut data = vec![0u8; msgs::size_of_topic(topic)];
        let header = Header::new(topic, 3, 0, 7, 2_000_000_001);
        let bytes = msgs::bytes_of(&header);
        data[..bytes.len()].copy_from_slice(bytes);
        data
    }

    #[test]
    fn conversions_give_the_views_of_their_topic_and_only_the_wanted_ones() {
        let mut views = Views::new();
        let mut seen = std::collections::BTreeSet::new();
        for topic in Topic::ALL {
            let data = zeroed_bytes(topic);
            let all = views.convert(topic, &data).expect("a whole message");
            let of = View::of(topic);
            for (view, json) in &all {
                assert!(of.contains(view), "{topic:?} gave {view:?}, not in View::of");
                let json: Value = serde_json::from_slice(json).expect("json");
                // A SceneUpdate stamps its deletions and entities instead.
                let stamped = if *view == View::Scene { &json["deletions"][0] } else { &json };
                assert_eq!(stamped["timestamp"], json!({"sec": 2, "nsec": 1}), "{view:?}");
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
    fn every_view_has_a_schema_titled_by_its_name() {
        for (i, v) in View::ALL.into_iter().enumerate() {
            assert_eq!(v.index(), i);
            assert_eq!(v.json_schema()["title"], v.schema_name());
            assert!(v.topic().starts_with('/'));
        }
    }
}
