//! The `/scene` view: a Foxglove SceneUpdate of the world a scene truth regenerates.

use std::collections::BTreeSet;

use math::{Pose, Rotation, Vector};
use msgs::{Header, SceneTruth, Topic};
use record::{Message, Recorder, RecorderOptions};
use scene::Scene;
use serde_json::Value;
use world::Catalogue;

/// Foxglove's published field names (docs.foxglove.dev, message schemas), per type.
const UPDATE: &[&str] = &["deletions", "entities"];
const DELETION: &[&str] = &["timestamp", "type", "id"];
const ENTITY: &[&str] = &[
    "timestamp",
    "frame_id",
    "id",
    "lifetime",
    "frame_locked",
    "metadata",
    "arrows",
    "cubes",
    "spheres",
    "cylinders",
    "lines",
    "triangles",
    "texts",
    "models",
];
const PRIMITIVES: [(&str, &[&str]); 8] = [
    ("arrows", &["pose", "shaft_length", "shaft_diameter", "head_length", "head_diameter", "color"]),
    ("cubes", &["pose", "size", "color"]),
    ("spheres", &["pose", "size", "color"]),
    ("cylinders", &["pose", "size", "bottom_scale", "top_scale", "color"]),
    ("lines", &["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]),
    ("triangles", &["pose", "points", "color", "colors", "indices"]),
    ("texts", &["pose", "billboard", "font_size", "scale_invariant", "color", "text"]),
    ("models", &["pose", "scale", "color", "override_color", "url", "media_type", "data"]),
];
/// The target's colour in the view.
const TARGET: [f64; 4] = [0.1, 0.85, 0.3, 1.0];

/// A seed whose scene has a task 1 (checked where used).
const SEED: u64 = 7;

fn truth(seed: u64, task_index: u32) -> Box<SceneTruth> {
    let mut s = msgs::zeroed::<SceneTruth>();
    s.header = Header::new(Topic::SceneTruth, 3, 0, 0, 5_000_000_007);
    s.scene_seed = seed;
    s.task_index = task_index;
    s
}

/// Records `truth` alone and reads the raw MCAP back: the /scene schema (name, JSON Schema) and
/// its one message.
fn scene_of(truth: &SceneTruth) -> (String, Value, Value) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut recorder = Recorder::create(&path, RecorderOptions::default()).expect("create");
    recorder.record(Message::encode(truth, 6_000_000_000)).expect("record");
    let counts = recorder.finish().expect("finish");
    assert_eq!(counts.foxglove_messages, 1);

    let bytes = std::fs::read(&path).expect("file");
    let mut found = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.topic != "/scene" {
            continue;
        }
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().expect("schema");
        assert_eq!(schema.encoding, "jsonschema");
        let json_schema: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        assert_eq!(json_schema["title"], schema.name.as_str());
        assert_eq!(m.log_time, 6_000_000_000);
        let update: Value = serde_json::from_slice(&m.data).expect("message is JSON");
        found.push((schema.name.clone(), json_schema, update));
    }
    assert_eq!(found.len(), 1, "one /scene message per truth");
    found.pop().expect("one")
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object().unwrap_or_else(|| panic!("not an object: {v}")).keys().map(String::as_str).collect()
}

fn names(list: &[&'static str]) -> BTreeSet<&'static str> {
    list.iter().copied().collect()
}

/// `value` has exactly `fields`, and so does the schema's `properties` for it.
fn has_fields(schema: &Value, value: &Value, fields: &[&'static str], what: &str) {
    assert_eq!(keys(&schema["properties"]), names(fields), "schema of {what}");
    assert_eq!(keys(value), names(fields), "{what}");
}

fn f(v: &Value) -> f32 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")) as f32
}

fn pose_of(v: &Value) -> Pose {
    let (p, o) = (&v["position"], &v["orientation"]);
    Pose::from_parts(
        Vector::new(f(&p["x"]), f(&p["y"]), f(&p["z"])),
        Rotation::from_xyzw(f(&o["x"]), f(&o["y"]), f(&o["z"]), f(&o["w"])),
    )
}

fn entity<'a>(update: &'a Value, id: &str) -> &'a Value {
    let list = update["entities"].as_array().expect("entities");
    list.iter().find(|e| e["id"] == id).unwrap_or_else(|| panic!("no entity {id}"))
}

fn list<'a>(v: &'a Value, field: &str) -> &'a Vec<Value> {
    v[field].as_array().unwrap_or_else(|| panic!("{field} is not an array"))
}

#[test]
fn scene_channel_is_a_scene_update_whose_fields_are_foxgloves() {
    let (name, schema, update) = scene_of(&truth(SEED, 1));
    assert_eq!(name, "foxglove.SceneUpdate");
    has_fields(&schema, &update, UPDATE, "SceneUpdate");

    let deletion_schema = &schema["properties"]["deletions"]["items"];
    let deletions = list(&update, "deletions");
    assert_eq!(deletions.len(), 1);
    has_fields(deletion_schema, &deletions[0], DELETION, "SceneEntityDeletion");
    assert_eq!(deletions[0]["type"], 1, "deletes every earlier entity");

    let entity_schema = &schema["properties"]["entities"]["items"];
    let pose_fields = ["position", "orientation"];
    for e in list(&update, "entities") {
        let id = e["id"].as_str().expect("id");
        has_fields(entity_schema, e, ENTITY, id);
        assert_eq!(e["frame_id"], "world", "{id}");
        assert_eq!((&e["lifetime"]["sec"], &e["lifetime"]["nsec"]), (&0.into(), &0.into()), "{id}");
        assert_eq!(e["timestamp"]["sec"], 5);
        assert_eq!(e["timestamp"]["nsec"], 7);
        for kv in list(e, "metadata") {
            has_fields(&entity_schema["properties"]["metadata"]["items"], kv, &["key", "value"], id);
        }
        for (field, fields) in PRIMITIVES {
            let item_schema = &entity_schema["properties"][field]["items"];
            for p in list(e, field) {
                let what = format!("{id} {field}");
                has_fields(item_schema, p, fields, &what);
                assert_eq!(keys(&p["pose"]), names(&pose_fields), "{what}");
                assert_eq!(keys(&p["pose"]["orientation"]), names(&["x", "y", "z", "w"]), "{what}");
                assert_eq!(keys(&p["color"]), names(&["r", "g", "b", "a"]), "{what}");
                if let Some(size) = p.get("size") {
                    assert_eq!(keys(size), names(&["x", "y", "z"]), "{what}");
                }
            }
        }
    }
}

#[test]
fn one_entity_per_object_plus_table_shelf_and_robot() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, _, update) = scene_of(&truth(SEED, 1));
    let ids: Vec<&str> = list(&update, "entities").iter().map(|e| e["id"].as_str().expect("id")).collect();
    let mut expected = vec!["table".to_string(), "shelf".to_string()];
    expected.extend((0..scene.objects.len()).map(|i| format!("pile/{i}")));
    expected.extend((0..scene.shelf_objects.len()).map(|i| format!("shelf_object/{i}")));
    expected.push("robot".to_string());
    assert_eq!(ids, expected);

    // The shelf's seven boards (four plates, two sides, the back) are cubes.
    assert_eq!(list(entity(&update, "shelf"), "cubes").len(), 7);
    // The robot: a cylinder and two spheres per collision capsule.
    let robot = entity(&update, "robot");
    let capsules = robot::collision::panda_capsules().len();
    assert_eq!((list(robot, "cylinders").len(), list(robot, "spheres").len()), (capsules, 2 * capsules));
}

#[test]
fn object_parts_lie_where_the_world_puts_them() {
    // Invariant: part j of pile object i is drawn at the world's pose of that part,
    // `object.pose * part.pose` (cylinders with Foxglove's z along parry's y).
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, _, update) = scene_of(&truth(SEED, 1));
    let placed = scene.objects.iter().enumerate().map(|(i, o)| (format!("pile/{i}"), o));
    let shelved = scene.shelf_objects.iter().enumerate().map(|(i, o)| (format!("shelf_object/{i}"), o));
    let mut kinds = BTreeSet::new();
    for (id, o) in placed.chain(shelved) {
        let e = entity(&update, &id);
        let model = catalogue.model(o.class);
        assert!(list(e, "metadata").iter().any(|kv| kv["key"] == "class" && kv["value"] == o.class.ycb_id()));
        let (mut cubes, mut cylinders, mut hulls) =
            (list(e, "cubes").iter(), list(e, "cylinders").iter(), list(e, "triangles").iter());
        for part in &model.parts {
            let want = o.pose * part.pose;
            if let Some(c) = part.shape.as_cuboid() {
                let cube = cubes.next().unwrap_or_else(|| panic!("{id}: a cube per cuboid"));
                assert_eq!(pose_of(&cube["pose"]), want, "{id}");
                assert_eq!(f(&cube["size"]["z"]), 2.0 * c.half_extents.z, "{id}");
                kinds.insert("cube");
            } else if let Some(c) = part.shape.as_cylinder() {
                let cyl = cylinders.next().unwrap_or_else(|| panic!("{id}: a cylinder per cylinder"));
                let drawn = pose_of(&cyl["pose"]);
                assert_eq!(drawn.translation, want.translation, "{id}");
                assert!((drawn.rotation * Vector::Z - want.rotation * Vector::Y).length() < 1e-5, "{id}");
                assert_eq!(f(&cyl["size"]["z"]), 2.0 * c.half_height, "{id}");
                assert_eq!(f(&cyl["size"]["x"]), 2.0 * c.radius, "{id}");
                kinds.insert("cylinder");
            } else {
                let hull = part
                    .shape
                    .as_convex_polyhedron()
                    .expect("built-in parts are cuboids, cylinders or hulls");
                let tris = hulls.next().unwrap_or_else(|| panic!("{id}: a triangle list per hull"));
                assert_eq!(pose_of(&tris["pose"]), want, "{id}");
                assert_eq!(list(tris, "points").len(), hull.points().len(), "{id}");
                kinds.insert("hull");
            }
        }
        assert!(cubes.next().is_none() && cylinders.next().is_none() && hulls.next().is_none(), "{id}");
    }
    // The seed exercises at least boxes and one other kind of part.
    assert!(kinds.contains("cube") && kinds.len() >= 2, "{kinds:?}");
}

#[test]
fn the_target_is_highlighted_and_labelled_with_its_task() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let task = scene.task(1).expect("seed 7 has a task 1");
    let (_, _, update) = scene_of(&truth(SEED, 1));
    let colour = |p: &Value| ["r", "g", "b", "a"].map(|k| p["color"][k].as_f64().expect("channel") as f32);
    let target = TARGET.map(|v| v as f32);
    for i in 0..scene.objects.len() {
        let e = entity(&update, &format!("pile/{i}"));
        let solids = ["cubes", "cylinders", "triangles"].into_iter().flat_map(|k| list(e, k));
        let texts = list(e, "texts");
        if i == task.target_index {
            assert!(solids.into_iter().all(|p| colour(p) == target), "pile/{i}");
            assert_eq!(texts.len(), 1);
            let label = texts[0]["text"].as_str().expect("text");
            assert!(label.contains(&task.prompt), "{label}");
            // Above the object.
            let z = pose_of(&texts[0]["pose"]).translation.z;
            assert!(z > scene.objects[i].pose.translation.z, "label at z = {z}");
        } else {
            assert!(solids.into_iter().all(|p| colour(p) != target), "pile/{i}");
            assert!(texts.is_empty(), "pile/{i}");
        }
    }
}

#[test]
fn a_task_the_scene_lacks_still_draws_the_scene_with_a_note() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, _, update) = scene_of(&truth(SEED, 99));
    let entities = list(&update, "entities");
    // Every object, no target, and a note naming the missing task.
    assert_eq!(entities.len(), scene.objects.len() + scene.shelf_objects.len() + 4);
    assert!(entities.iter().all(|e| list(e, "metadata").iter().all(|kv| kv["value"] != "target")));
    let note = list(entity(&update, "note"), "texts")[0]["text"].as_str().expect("text").to_string();
    assert!(note.contains("99"), "{note}");
}

#[test]
fn consecutive_tasks_of_one_scene_each_get_their_own_target() {
    // One recorder, tasks 0 and 1 of one scene, then another scene: the scene is generated once
    // for both tasks, and each update must still be the one a fresh view gives.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut recorder = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let truths = [truth(SEED, 0), truth(SEED, 1), truth(SEED + 1, 0)];
    for t in &truths {
        recorder.record(Message::encode(&**t, 6_000_000_000)).expect("record");
    }
    recorder.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("file");
    let updates: Vec<Value> = mcap::MessageStream::new(&bytes)
        .expect("stream")
        .map(|m| m.expect("message"))
        .filter(|m| m.channel.topic == "/scene")
        .map(|m| serde_json::from_slice(&m.data).expect("JSON"))
        .collect();
    assert_eq!(updates.len(), 3);
    for (t, update) in truths.iter().zip(&updates) {
        let (_, _, alone) = scene_of(t);
        assert_eq!(update, &alone, "seed {} task {}", t.scene_seed, t.task_index);
    }
    assert_ne!(updates[0], updates[1], "another task, another target");
}
