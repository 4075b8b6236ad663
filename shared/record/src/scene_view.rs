//! The `/scene` view: the world of an episode as a `foxglove.SceneUpdate`, drawn when its
//! `scene_truth` is recorded.
//!
//! A scene truth carries only a seed and a task index; the scene regenerates bit for bit from
//! the seed (`scene::Scene::generate`, with the built-in catalogue every process of the graph
//! uses), so the view shows the world the executor acts in. One update per truth, every entity
//! in frame `world`, kept until the next update (zero lifetime):
//!
//! - `table` and `shelf`: the table top and the shelf's boards, as cubes.
//! - `pile/<i>`: pile object `i`, one primitive per convex part of its model: a cuboid as a
//!   cube, a cylinder as a cylinder, a convex hull as a triangle list (exact, not a box around
//!   it). Parts keep the catalogue's colours, except the task's target: it is drawn in
//!   [`TARGET`] and carries a text label with the task.
//! - `shelf_object/<i>`: the objects standing on the shelf before the task.
//! - `robot`: the Panda at `robot::panda::HOME`, its capsule collision model as a cylinder and
//!   two spheres per capsule ([`ARM`]), the suction tool's capsules in [`TOOL`].
//!
//! Each update first deletes every entity of the topic (deletion type ALL), so an episode with
//! fewer objects leaves none of the last one's behind. A view must not fail the recording: a
//! seed that does not regenerate, or a task index its scene lacks, still gives an update, with
//! a `note` entity saying what is missing.
//!
//! Regenerating drops the pile in rapier again, as the executor does: about 70 ms per scene on
//! the recorder's view thread (once for consecutive tasks of one scene), and some 25 kB of
//! JSON per update.

use std::f32::consts::FRAC_PI_2;

use math::{Pose, Rotation, Vector, pose_to_array};
use msgs::SceneTruth;
use parry3d::shape::Shape;
use robot::collision::panda_capsules;
use robot::panda::{self, HOME, TIP};
use scene::Scene;
use serde_json::{Value, json};
use world::layout::{StaticPart, table_and_floor};
use world::shelf::shelf_parts;
use world::{Catalogue, ObjectModel};

use crate::foxglove::{pose, time};

/// The target's colour (RGBA, 0-1).
pub(crate) const TARGET: [f32; 4] = [0.1, 0.85, 0.3, 1.0];
/// The arm's colour.
pub(crate) const ARM: [f32; 4] = [0.92, 0.92, 0.92, 1.0];
/// The suction tool's colour.
pub(crate) const TOOL: [f32; 4] = [0.25, 0.25, 0.28, 1.0];
/// The task label's colour.
const LABEL: [f32; 4] = [1.0, 1.0, 1.0, 1.0];
/// A note's colour (something could not be drawn).
const NOTE: [f32; 4] = [1.0, 0.35, 0.2, 1.0];
/// Foxglove's `SceneEntityDeletionType` ALL.
const DELETE_ALL: u32 = 1;
/// Label height above the target's bounding box, m.
const LABEL_GAP: f32 = 0.05;

/// Draws scene truths; the catalogue is built on the first one.
#[derive(Default)]
pub(crate) struct SceneView {
    catalogue: Option<Catalogue>,
    /// The last scene generated and its seed: a scene set's tasks of one scene come one after
    /// another, and generating drops the whole pile in physics again.
    last: Option<(u64, Result<Scene, String>)>,
}

impl SceneView {
    /// The `SceneUpdate` JSON of `truth`'s scene, stamped with its header's capture time.
    pub(crate) fn update(&mut self, truth: &SceneTruth) -> Vec<u8> {
        let catalogue = self.catalogue.get_or_insert_with(Catalogue::builtin);
        let t = time(&truth.header);
        let table: Vec<StaticPart> = table_and_floor().into_iter().filter(|p| p.name == "table").collect();
        let mut entities = vec![fixture("table", &table), fixture("shelf", &shelf_parts())];
        let seed = truth.scene_seed;
        if self.last.as_ref().is_some_and(|(last, _)| *last != seed) {
            self.last = None;
        }
        let (_, generated) = self
            .last
            .get_or_insert_with(|| (seed, Scene::generate(catalogue, seed).map_err(|e| e.to_string())));
        match generated {
            Ok(scene) => {
                let task = scene.task(truth.task_index as usize);
                let target = task.as_ref().ok().map(|task| task.target_index);
                for (i, o) in scene.objects.iter().enumerate() {
                    let model = catalogue.model(o.class);
                    let is_target = target == Some(i);
                    let mut e = object(format!("pile/{i}"), model, o.pose, is_target.then_some(TARGET));
                    e.meta("role", if is_target { "target" } else { "pile" });
                    if let (true, Ok(task)) = (is_target, &task) {
                        let top = model.world_aabb(o.pose).maxs.z + LABEL_GAP;
                        let at = Vector::new(o.pose.translation.x, o.pose.translation.y, top);
                        let words = format!("task {}: {}", truth.task_index, task.prompt);
                        e.texts.push(text(at, &words, LABEL));
                        e.meta("task", &task.prompt);
                        e.meta("level", task.level.name());
                        e.meta("face", task.face.name());
                    }
                    entities.push(e);
                }
                for (i, o) in scene.shelf_objects.iter().enumerate() {
                    let mut e = object(format!("shelf_object/{i}"), catalogue.model(o.class), o.pose, None);
                    e.meta("role", "shelf object");
                    entities.push(e);
                }
                if let Err(why) = task {
                    entities.push(note(&format!("seed {}: {why}", truth.scene_seed)));
                }
            }
            Err(why) => entities.push(note(&format!("seed {}: {why}", truth.scene_seed))),
        }
        entities.push(robot_at_home());
        let entities: Vec<Value> = entities.iter().map(|e| e.json(&t)).collect();
        json!({"deletions": [{"timestamp": t, "type": DELETE_ALL, "id": ""}], "entities": entities})
            .to_string()
            .into_bytes()
    }
}

/// One `SceneEntity` under construction (the primitive lists it fills; arrows, lines and
/// models stay empty).
#[derive(Default)]
struct Entity {
    id: String,
    metadata: Vec<Value>,
    cubes: Vec<Value>,
    spheres: Vec<Value>,
    cylinders: Vec<Value>,
    triangles: Vec<Value>,
    texts: Vec<Value>,
}

impl Entity {
    fn new(id: impl Into<String>) -> Entity {
        Entity { id: id.into(), ..Entity::default() }
    }

    fn meta(&mut self, key: &str, value: &str) {
        self.metadata.push(json!({"key": key, "value": value}));
    }

    /// A part of shape `shape` at world pose `at`. A shape other than a cuboid, cylinder or
    /// convex polyhedron (none in the built-in catalogue) is drawn as its bounding box.
    fn add_shape(&mut self, at: Pose, shape: &dyn Shape, colour: [f32; 4]) {
        if let Some(c) = shape.as_cuboid() {
            self.cubes.push(solid(at, 2.0 * c.half_extents, colour));
        } else if let Some(c) = shape.as_cylinder() {
            // parry's cylinders run along their y axis, Foxglove's along z: turn z onto y.
            let at = at * Pose::from_rotation(Rotation::from_rotation_x(-FRAC_PI_2));
            let size = Vector::new(2.0 * c.radius, 2.0 * c.radius, 2.0 * c.half_height);
            self.cylinders.push(cylinder(at, size, colour));
        } else if let Some(c) = shape.as_convex_polyhedron() {
            let (points, faces) = c.to_trimesh();
            let points: Vec<Value> = points.iter().map(|p| json!({"x": p.x, "y": p.y, "z": p.z})).collect();
            let indices: Vec<u32> = faces.into_iter().flatten().collect();
            self.triangles.push(json!({
                "pose": pose_json(&at), "points": points, "color": color(colour), "colors": [],
                "indices": indices}));
        } else {
            let aabb = shape.compute_local_aabb();
            self.cubes.push(solid(at * Pose::from_translation(aabb.center()), aabb.extents(), colour));
        }
    }

    /// A capsule from `a` to `b` (world points): a cylinder and a sphere at each end.
    fn add_capsule(&mut self, a: Vector, b: Vector, radius: f32, colour: [f32; 4]) {
        let axis = b - a;
        let d = 2.0 * radius;
        let turn = Rotation::from_rotation_arc(Vector::Z, axis.normalize_or(Vector::Z));
        let size = Vector::new(d, d, axis.length());
        self.cylinders.push(cylinder(Pose::from_parts(0.5 * (a + b), turn), size, colour));
        for end in [a, b] {
            self.spheres.push(solid(Pose::from_translation(end), Vector::splat(d), colour));
        }
    }

    fn json(&self, t: &Value) -> Value {
        json!({
            "timestamp": t, "frame_id": "world", "id": self.id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": self.metadata,
            "arrows": [], "cubes": self.cubes, "spheres": self.spheres,
            "cylinders": self.cylinders, "lines": [], "triangles": self.triangles,
            "texts": self.texts, "models": [],
        })
    }
}

/// A catalogue object at `at`, in its parts' colours or all in `colour`.
fn object(id: String, model: &ObjectModel, at: Pose, colour: Option<[f32; 4]>) -> Entity {
    let mut e = Entity::new(id);
    e.meta("class", model.class.ycb_id());
    for part in &model.parts {
        e.add_shape(at * part.pose, &*part.shape, colour.unwrap_or_else(|| rgb(part.colour)));
    }
    e
}

/// Fixed parts of the environment, in their own colours.
fn fixture(id: &str, parts: &[StaticPart]) -> Entity {
    let mut e = Entity::new(id);
    for p in parts {
        e.add_shape(p.pose, &*p.shape, rgb(p.colour));
    }
    e
}

/// The Panda's collision capsules at the home configuration.
fn robot_at_home() -> Entity {
    let frames = panda::frames(&HOME);
    let mut e = Entity::new("robot");
    e.meta("joints", "home");
    for c in panda_capsules() {
        let f = frames[c.link];
        let colour = if c.link == TIP { TOOL } else { ARM };
        e.add_capsule(f.transform_point(c.a), f.transform_point(c.b), c.radius, colour);
    }
    e
}

/// A text-only entity above the table saying what could not be drawn.
fn note(words: &str) -> Entity {
    let mut e = Entity::new("note");
    e.texts.push(text(Vector::new(0.5, 0.0, 0.6), words, NOTE));
    e
}

/// An opaque colour from 0-255 channels.
fn rgb(c: world::Colour) -> [f32; 4] {
    let [r, g, b] = c.map(|v| f32::from(v) / 255.0);
    [r, g, b, 1.0]
}

fn color(c: [f32; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn pose_json(p: &Pose) -> Value {
    pose(&pose_to_array(p))
}

fn vector(v: Vector) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

/// A cube or sphere: pose, size, color.
fn solid(at: Pose, size: Vector, colour: [f32; 4]) -> Value {
    json!({"pose": pose_json(&at), "size": vector(size), "color": color(colour)})
}

fn cylinder(at: Pose, size: Vector, colour: [f32; 4]) -> Value {
    json!({"pose": pose_json(&at), "size": vector(size), "bottom_scale": 1.0, "top_scale": 1.0,
           "color": color(colour)})
}

/// A label that always faces the camera, 14 px high.
fn text(at: Vector, words: &str, colour: [f32; 4]) -> Value {
    json!({"pose": pose_json(&Pose::from_translation(at)), "billboard": true, "font_size": 14.0,
           "scale_invariant": true, "color": color(colour), "text": words})
}

/// The `properties` of the SceneUpdate JSON Schema, built from the shared `time`, `pose` and
/// `vector3` schemas. Every field of Foxglove's SceneEntity and of its primitives is listed,
/// also those of the lists this view leaves empty, so that the schema describes the types whole.
pub(crate) fn schema_properties(time: &Value, pose: &Value, vector3: &Value) -> Value {
    let number = json!({"type": "number"});
    let string = json!({"type": "string"});
    let boolean = json!({"type": "boolean"});
    let index = json!({"type": "integer", "minimum": 0});
    let array = |items: &Value| json!({"type": "array", "items": items});
    let object = |properties: Value| json!({"type": "object", "properties": properties});
    let color = object(json!({"r": number, "g": number, "b": number, "a": number}));
    let solid = object(json!({"pose": pose, "size": vector3, "color": color}));
    let cylinder = object(json!({
        "pose": pose, "size": vector3, "bottom_scale": number, "top_scale": number, "color": color}));
    let triangles = object(json!({
        "pose": pose, "points": array(vector3), "color": color, "colors": array(&color),
        "indices": array(&index)}));
    let text = object(json!({
        "pose": pose, "billboard": boolean, "font_size": number, "scale_invariant": boolean,
        "color": color, "text": string}));
    let arrow = object(json!({
        "pose": pose, "shaft_length": number, "shaft_diameter": number, "head_length": number,
        "head_diameter": number, "color": color}));
    let line = object(json!({
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": pose, "thickness": number, "scale_invariant": boolean, "points": array(vector3),
        "color": color, "colors": array(&color), "indices": array(&index)}));
    let model = object(json!({
        "pose": pose, "scale": vector3, "color": color, "override_color": boolean, "url": string,
        "media_type": string, "data": {"type": "string", "contentEncoding": "base64"}}));
    let key_value = object(json!({"key": string, "value": string}));
    let duration = object(json!({"sec": {"type": "integer"}, "nsec": index}));
    let entity = object(json!({
        "timestamp": time, "frame_id": string, "id": string, "lifetime": duration,
        "frame_locked": boolean, "metadata": array(&key_value), "arrows": array(&arrow),
        "cubes": array(&solid), "spheres": array(&solid), "cylinders": array(&cylinder),
        "lines": array(&line), "triangles": array(&triangles), "texts": array(&text),
        "models": array(&model)}));
    let deletion = object(json!({
        "timestamp": time,
        "type": {"type": "integer", "description": "foxglove.SceneEntityDeletionType (0 MATCHING_ID, 1 ALL)"},
        "id": string}));
    json!({"deletions": array(&deletion), "entities": array(&entity)})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(v: &Value) -> f32 {
        v.as_f64().expect("number") as f32
    }

    fn pose_of(v: &Value) -> Pose {
        let (p, o) = (&v["position"], &v["orientation"]);
        Pose::from_parts(
            Vector::new(f(&p["x"]), f(&p["y"]), f(&p["z"])),
            Rotation::from_xyzw(f(&o["x"]), f(&o["y"]), f(&o["z"]), f(&o["w"])),
        )
    }

    #[test]
    fn a_cylinder_keeps_its_axis_and_size() {
        // Invariant: Foxglove's cylinder z axis is parry's y axis, its height parry's 2 h.
        let shape = parry3d::shape::Cylinder::new(0.05, 0.02);
        let at = Pose::from_parts(Vector::new(0.1, 0.2, 0.3), Rotation::from_rotation_z(0.4));
        let mut e = Entity::new("c");
        e.add_shape(at, &shape, TARGET);
        let c = &e.cylinders[0];
        let drawn = pose_of(&c["pose"]);
        assert!((drawn.rotation * Vector::Z - at.rotation * Vector::Y).length() < 1e-6);
        assert!((drawn.translation - at.translation).length() < 1e-7);
        assert_eq!([f(&c["size"]["x"]), f(&c["size"]["y"]), f(&c["size"]["z"])], [0.04, 0.04, 0.1]);
    }

    #[test]
    fn a_capsule_spans_its_segment() {
        // Invariant: the cylinder's end faces lie on the segment's ends, where the spheres are.
        let (a, b) = (Vector::new(0.0, 0.0, 0.3), Vector::new(0.2, 0.1, 0.5));
        let mut e = Entity::new("c");
        e.add_capsule(a, b, 0.06, ARM);
        let c = &e.cylinders[0];
        let drawn = pose_of(&c["pose"]);
        let half = 0.5 * f(&c["size"]["z"]);
        assert!((drawn.transform_point(Vector::new(0.0, 0.0, -half)) - a).length() < 1e-6);
        assert!((drawn.transform_point(Vector::new(0.0, 0.0, half)) - b).length() < 1e-6);
        let centres: Vec<Vector> = e.spheres.iter().map(|s| pose_of(&s["pose"]).translation).collect();
        assert_eq!(centres, vec![a, b]);
        assert_eq!(f(&e.spheres[0]["size"]["x"]), 0.12);
    }

    #[test]
    fn a_hull_becomes_its_triangles() {
        let pts = [Vector::ZERO, Vector::X, Vector::Y, Vector::Z];
        let hull = parry3d::shape::ConvexPolyhedron::from_convex_hull(&pts).expect("hull");
        let mut e = Entity::new("h");
        e.add_shape(Pose::IDENTITY, &hull, TARGET);
        let t = &e.triangles[0];
        assert_eq!(t["points"].as_array().expect("points").len(), 4);
        // A tetrahedron: four faces of three corners.
        assert_eq!(t["indices"].as_array().expect("indices").len(), 12);
    }

    #[test]
    fn robot_tool_ends_at_the_tip() {
        // The tool's last capsule ends 5 mm short of the suction tip of the home pose.
        let robot = robot_at_home();
        let tip = panda::tip_pose(&HOME).translation;
        let sphere = robot.spheres.last().expect("sphere");
        let last = pose_of(&sphere["pose"]).translation;
        let gap = (last - tip).length() - 0.5 * f(&sphere["size"]["x"]);
        assert!((gap - 0.005).abs() < 1e-4, "the tool ends {gap} m short of the tip");
        assert_eq!(robot.cylinders.len(), panda_capsules().len());
    }
}
