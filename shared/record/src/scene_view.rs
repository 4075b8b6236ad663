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
//! the recorder's view thread (once for consecutive tasks of one scene).

use std::f32::consts::FRAC_PI_2;

use foxglove::schemas::scene_entity_deletion::Type as DeletionType;
use foxglove::schemas::{
    Color, CubePrimitive, CylinderPrimitive, Duration, KeyValuePair, Point3, SceneEntity,
    SceneEntityDeletion, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, TriangleListPrimitive,
};
use math::{Pose, Rotation, Vector, pose_to_array};
use msgs::SceneTruth;
use parry3d::shape::Shape;
use robot::collision::panda_capsules;
use robot::panda::{self, HOME, TIP};
use scene::Scene;
use world::layout::{StaticPart, table_and_floor};
use world::shelf::shelf_parts;
use world::{Catalogue, ObjectModel};

use crate::foxglove::{pose, timestamp};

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
    /// The `SceneUpdate` of `truth`'s scene, stamped with its header's capture time.
    pub(crate) fn update(&mut self, truth: &SceneTruth) -> SceneUpdate {
        let catalogue = self.catalogue.get_or_insert_with(Catalogue::builtin);
        let t = timestamp(&truth.header);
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
        SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: Some(t),
                r#type: DeletionType::All as i32,
                id: String::new(),
            }],
            entities: entities.into_iter().map(|e| e.stamped(t)).collect(),
        }
    }
}

/// One `SceneEntity` under construction: the primitive lists it fills (arrows, lines and
/// models stay empty).
struct Entity(SceneEntity);

impl std::ops::Deref for Entity {
    type Target = SceneEntity;
    fn deref(&self) -> &SceneEntity {
        &self.0
    }
}

impl std::ops::DerefMut for Entity {
    fn deref_mut(&mut self) -> &mut SceneEntity {
        &mut self.0
    }
}

impl Entity {
    fn new(id: impl Into<String>) -> Entity {
        Entity(SceneEntity {
            frame_id: "world".into(),
            id: id.into(),
            lifetime: Some(Duration::new(0, 0)),
            ..SceneEntity::default()
        })
    }

    fn meta(&mut self, key: &str, value: &str) {
        self.metadata.push(KeyValuePair { key: key.into(), value: value.into() });
    }

    /// A part of shape `shape` at world pose `at`. A shape other than a cuboid, cylinder or
    /// convex polyhedron (none in the built-in catalogue) is drawn as its bounding box.
    fn add_shape(&mut self, at: Pose, shape: &dyn Shape, colour: [f32; 4]) {
        if let Some(c) = shape.as_cuboid() {
            self.cubes.push(cube(at, 2.0 * c.half_extents, colour));
        } else if let Some(c) = shape.as_cylinder() {
            // parry's cylinders run along their y axis, Foxglove's along z: turn z onto y.
            let at = at * Pose::from_rotation(Rotation::from_rotation_x(-FRAC_PI_2));
            let size = Vector::new(2.0 * c.radius, 2.0 * c.radius, 2.0 * c.half_height);
            self.cylinders.push(cylinder(at, size, colour));
        } else if let Some(c) = shape.as_convex_polyhedron() {
            let (points, faces) = c.to_trimesh();
            let points = points
                .iter()
                .map(|p| Point3 { x: f64::from(p.x), y: f64::from(p.y), z: f64::from(p.z) })
                .collect();
            self.triangles.push(TriangleListPrimitive {
                pose: Some(pose_of(&at)),
                points,
                color: Some(color(colour)),
                colors: Vec::new(),
                indices: faces.into_iter().flatten().collect(),
            });
        } else {
            let aabb = shape.compute_local_aabb();
            self.cubes.push(cube(at * Pose::from_translation(aabb.center()), aabb.extents(), colour));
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
            self.spheres.push(SpherePrimitive {
                pose: Some(pose_of(&Pose::from_translation(end))),
                size: Some(vector(Vector::splat(d))),
                color: Some(color(colour)),
            });
        }
    }

    fn stamped(self, t: Timestamp) -> SceneEntity {
        SceneEntity { timestamp: Some(t), ..self.0 }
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

fn color(c: [f32; 4]) -> Color {
    let [r, g, b, a] = c.map(f64::from);
    Color { r, g, b, a }
}

fn pose_of(p: &Pose) -> foxglove::schemas::Pose {
    pose(&pose_to_array(p))
}

fn vector(v: Vector) -> foxglove::schemas::Vector3 {
    foxglove::schemas::Vector3 { x: f64::from(v.x), y: f64::from(v.y), z: f64::from(v.z) }
}

fn cube(at: Pose, size: Vector, colour: [f32; 4]) -> CubePrimitive {
    CubePrimitive { pose: Some(pose_of(&at)), size: Some(vector(size)), color: Some(color(colour)) }
}

fn cylinder(at: Pose, size: Vector, colour: [f32; 4]) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: Some(pose_of(&at)),
        size: Some(vector(size)),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color(colour)),
    }
}

/// A label that always faces the camera, 14 px high.
fn text(at: Vector, words: &str, colour: [f32; 4]) -> TextPrimitive {
    TextPrimitive {
        pose: Some(pose_of(&Pose::from_translation(at))),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(color(colour)),
        text: words.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose_back(p: &Option<foxglove::schemas::Pose>) -> Pose {
        let p = p.as_ref().expect("a pose");
        let (v, o) = (p.position.as_ref().expect("position"), p.orientation.as_ref().expect("orientation"));
        Pose::from_parts(
            Vector::new(v.x as f32, v.y as f32, v.z as f32),
            Rotation::from_xyzw(o.x as f32, o.y as f32, o.z as f32, o.w as f32),
        )
    }

    fn size_of(s: &Option<foxglove::schemas::Vector3>) -> [f32; 3] {
        let s = s.as_ref().expect("a size");
        [s.x as f32, s.y as f32, s.z as f32]
    }

    #[test]
    fn a_cylinder_keeps_its_axis_and_size() {
        // Invariant: Foxglove's cylinder z axis is parry's y axis, its height parry's 2 h.
        let shape = parry3d::shape::Cylinder::new(0.05, 0.02);
        let at = Pose::from_parts(Vector::new(0.1, 0.2, 0.3), Rotation::from_rotation_z(0.4));
        let mut e = Entity::new("c");
        e.add_shape(at, &shape, TARGET);
        let c = &e.cylinders[0];
        let drawn = pose_back(&c.pose);
        assert!((drawn.rotation * Vector::Z - at.rotation * Vector::Y).length() < 1e-6);
        assert!((drawn.translation - at.translation).length() < 1e-7);
        assert_eq!(size_of(&c.size), [0.04, 0.04, 0.1]);
    }

    #[test]
    fn a_capsule_spans_its_segment() {
        // Invariant: the cylinder's end faces lie on the segment's ends, where the spheres are.
        let (a, b) = (Vector::new(0.0, 0.0, 0.3), Vector::new(0.2, 0.1, 0.5));
        let mut e = Entity::new("c");
        e.add_capsule(a, b, 0.06, ARM);
        let c = &e.cylinders[0];
        let drawn = pose_back(&c.pose);
        let half = 0.5 * size_of(&c.size)[2];
        assert!((drawn.transform_point(Vector::new(0.0, 0.0, -half)) - a).length() < 1e-6);
        assert!((drawn.transform_point(Vector::new(0.0, 0.0, half)) - b).length() < 1e-6);
        let centres: Vec<Vector> = e.spheres.iter().map(|s| pose_back(&s.pose).translation).collect();
        assert_eq!(centres, vec![a, b]);
        assert_eq!(size_of(&e.spheres[0].size)[0], 0.12);
    }

    #[test]
    fn a_hull_becomes_its_triangles() {
        let pts = [Vector::ZERO, Vector::X, Vector::Y, Vector::Z];
        let hull = parry3d::shape::ConvexPolyhedron::from_convex_hull(&pts).expect("hull");
        let mut e = Entity::new("h");
        e.add_shape(Pose::IDENTITY, &hull, TARGET);
        let t = &e.triangles[0];
        assert_eq!(t.points.len(), 4);
        // A tetrahedron: four faces of three corners.
        assert_eq!(t.indices.len(), 12);
    }

    #[test]
    fn robot_tool_ends_at_the_tip() {
        // The tool's last capsule ends 5 mm short of the suction tip of the home pose.
        let robot = robot_at_home();
        let tip = panda::tip_pose(&HOME).translation;
        let sphere = robot.spheres.last().expect("sphere");
        let last = pose_back(&sphere.pose).translation;
        let gap = (last - tip).length() - 0.5 * size_of(&sphere.size)[0];
        assert!((gap - 0.005).abs() < 1e-4, "the tool ends {gap} m short of the tip");
        assert_eq!(robot.cylinders.len(), panda_capsules().len());
    }
}
