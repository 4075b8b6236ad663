//! The `/scene` view: a Foxglove SceneUpdate of the world a scene truth regenerates.

use std::collections::BTreeSet;

use foxglove::schemas::{Color, SceneEntity, SceneUpdate};
use math::{Pose, Rotation, Vector};
use msgs::{Header, SceneTruth, Topic};
use prost::Message as _;
use record::{Message, Recorder, RecorderOptions};
use scene::Scene;
use world::Catalogue;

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

/// Records `truth` alone and reads the raw MCAP back: the /scene schema's name and its one
/// message, decoded.
fn scene_of(truth: &SceneTruth) -> (String, SceneUpdate) {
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
        assert_eq!(m.channel.message_encoding, "protobuf");
        let schema = m.channel.schema.as_ref().expect("schema");
        assert_eq!(schema.encoding, "protobuf");
        let sdk = <SceneUpdate as foxglove::Encode>::get_schema().expect("the SDK's schema");
        assert_eq!(&*schema.data, &*sdk.data, "the SDK's descriptor set");
        assert_eq!(m.log_time, 6_000_000_000);
        let update = SceneUpdate::decode(&*m.data).expect("a SceneUpdate");
        found.push((schema.name.clone(), update));
    }
    assert_eq!(found.len(), 1, "one /scene message per truth");
    found.pop().expect("one")
}

fn pose_of(p: &Option<foxglove::schemas::Pose>) -> Pose {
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

fn entity<'a>(update: &'a SceneUpdate, id: &str) -> &'a SceneEntity {
    update.entities.iter().find(|e| e.id == id).unwrap_or_else(|| panic!("no entity {id}"))
}

#[test]
fn scene_channel_is_a_scene_update_stamped_in_the_world_frame() {
    let (name, update) = scene_of(&truth(SEED, 1));
    assert_eq!(name, "foxglove.SceneUpdate");
    assert_eq!(update.deletions.len(), 1);
    assert_eq!(update.deletions[0].r#type, 1, "deletes every earlier entity");
    for e in &update.entities {
        assert_eq!(e.frame_id, "world", "{}", e.id);
        let life: prost_types::Duration = e.lifetime.expect("a lifetime").into();
        assert_eq!((life.seconds, life.nanos), (0, 0), "{}", e.id);
        let t: prost_types::Timestamp = e.timestamp.expect("a timestamp").into();
        assert_eq!((t.seconds, t.nanos), (5, 7), "{}", e.id);
        // Every primitive is placed and coloured.
        let placed =
            e.cubes.iter().map(|p| (&p.pose, &p.color)).chain(e.spheres.iter().map(|p| (&p.pose, &p.color)));
        let placed = placed.chain(e.cylinders.iter().map(|p| (&p.pose, &p.color)));
        let placed = placed.chain(e.triangles.iter().map(|p| (&p.pose, &p.color)));
        for (pose, color) in placed.chain(e.texts.iter().map(|p| (&p.pose, &p.color))) {
            assert!(
                pose.as_ref().is_some_and(|p| p.position.is_some() && p.orientation.is_some()),
                "{}",
                e.id
            );
            assert!(color.is_some(), "{}", e.id);
        }
    }
}

#[test]
fn one_entity_per_object_plus_table_shelf_and_robot() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, update) = scene_of(&truth(SEED, 1));
    let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
    let mut expected = vec!["table".to_string(), "shelf".to_string()];
    expected.extend((0..scene.objects.len()).map(|i| format!("pile/{i}")));
    expected.extend((0..scene.shelf_objects.len()).map(|i| format!("shelf_object/{i}")));
    expected.push("robot".to_string());
    assert_eq!(ids, expected);

    // The shelf's seven boards (four plates, two sides, the back) are cubes.
    assert_eq!(entity(&update, "shelf").cubes.len(), 7);
    // The robot: a cylinder and two spheres per collision capsule.
    let robot = entity(&update, "robot");
    let capsules = robot::collision::panda_capsules().len();
    assert_eq!((robot.cylinders.len(), robot.spheres.len()), (capsules, 2 * capsules));
}

#[test]
fn object_parts_lie_where_the_world_puts_them() {
    // Invariant: part j of pile object i is drawn at the world's pose of that part,
    // `object.pose * part.pose` (cylinders with Foxglove's z along parry's y).
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, update) = scene_of(&truth(SEED, 1));
    let placed = scene.objects.iter().enumerate().map(|(i, o)| (format!("pile/{i}"), o));
    let shelved = scene.shelf_objects.iter().enumerate().map(|(i, o)| (format!("shelf_object/{i}"), o));
    let mut kinds = BTreeSet::new();
    for (id, o) in placed.chain(shelved) {
        let e = entity(&update, &id);
        let model = catalogue.model(o.class);
        assert!(e.metadata.iter().any(|kv| kv.key == "class" && kv.value == o.class.ycb_id()));
        let (mut cubes, mut cylinders, mut hulls) = (e.cubes.iter(), e.cylinders.iter(), e.triangles.iter());
        for part in &model.parts {
            let want = o.pose * part.pose;
            if let Some(c) = part.shape.as_cuboid() {
                let cube = cubes.next().unwrap_or_else(|| panic!("{id}: a cube per cuboid"));
                assert_eq!(pose_of(&cube.pose), want, "{id}");
                assert_eq!(size_of(&cube.size)[2], 2.0 * c.half_extents.z, "{id}");
                kinds.insert("cube");
            } else if let Some(c) = part.shape.as_cylinder() {
                let cyl = cylinders.next().unwrap_or_else(|| panic!("{id}: a cylinder per cylinder"));
                let drawn = pose_of(&cyl.pose);
                assert_eq!(drawn.translation, want.translation, "{id}");
                assert!((drawn.rotation * Vector::Z - want.rotation * Vector::Y).length() < 1e-5, "{id}");
                assert_eq!(size_of(&cyl.size)[2], 2.0 * c.half_height, "{id}");
                assert_eq!(size_of(&cyl.size)[0], 2.0 * c.radius, "{id}");
                kinds.insert("cylinder");
            } else {
                let hull = part
                    .shape
                    .as_convex_polyhedron()
                    .expect("built-in parts are cuboids, cylinders or hulls");
                let tris = hulls.next().unwrap_or_else(|| panic!("{id}: a triangle list per hull"));
                assert_eq!(pose_of(&tris.pose), want, "{id}");
                assert_eq!(tris.points.len(), hull.points().len(), "{id}");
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
    let (_, update) = scene_of(&truth(SEED, 1));
    let colour = |c: &Option<Color>| {
        let c = c.as_ref().expect("a colour");
        [c.r, c.g, c.b, c.a].map(|v| v as f32)
    };
    let target = TARGET.map(|v| v as f32);
    for i in 0..scene.objects.len() {
        let e = entity(&update, &format!("pile/{i}"));
        let solids: Vec<[f32; 4]> = e
            .cubes
            .iter()
            .map(|p| colour(&p.color))
            .chain(e.cylinders.iter().map(|p| colour(&p.color)))
            .chain(e.triangles.iter().map(|p| colour(&p.color)))
            .collect();
        if i == task.target_index {
            assert!(solids.iter().all(|c| *c == target), "pile/{i}");
            assert_eq!(e.texts.len(), 1);
            let label = &e.texts[0].text;
            assert!(label.contains(&task.prompt), "{label}");
            // Above the object.
            let z = pose_of(&e.texts[0].pose).translation.z;
            assert!(z > scene.objects[i].pose.translation.z, "label at z = {z}");
        } else {
            assert!(solids.iter().all(|c| *c != target), "pile/{i}");
            assert!(e.texts.is_empty(), "pile/{i}");
        }
    }
}

#[test]
fn a_task_the_scene_lacks_still_draws_the_scene_with_a_note() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, SEED).expect("scene");
    let (_, update) = scene_of(&truth(SEED, 99));
    // Every object, no target, and a note naming the missing task.
    assert_eq!(update.entities.len(), scene.objects.len() + scene.shelf_objects.len() + 4);
    assert!(update.entities.iter().all(|e| e.metadata.iter().all(|kv| kv.value != "target")));
    let note = &entity(&update, "note").texts[0].text;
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
    let updates: Vec<SceneUpdate> = mcap::MessageStream::new(&bytes)
        .expect("stream")
        .map(|m| m.expect("message"))
        .filter(|m| m.channel.topic == "/scene")
        .map(|m| SceneUpdate::decode(&*m.data).expect("a SceneUpdate"))
        .collect();
    assert_eq!(updates.len(), 3);
    for (t, update) in truths.iter().zip(&updates) {
        let (_, alone) = scene_of(t);
        assert_eq!(update, &alone, "seed {} task {}", t.scene_seed, t.task_index);
    }
    assert_ne!(updates[0], updates[1], "another task, another target");
}
