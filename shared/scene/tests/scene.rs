//! Scene-level invariants: piles at rest, tasks, the camera frame against an independent ray
//! cast, scenes with mesh models.

use math::Vector;
use parry3d::query::Ray;
use scene::Scene;
use world::layout::{TABLE_TOP_Z, environment, in_pile_area, over_table, pile_camera};
use world::render::{SEGMENT_BACKGROUND, segment_of_pile_object};
use world::{Catalogue, ObjectClass, Simulation, WorldError};

mod piles {
    use super::*;

    #[test]
    fn same_seed_gives_identical_piles() {
        let cat = Catalogue::builtin();
        let a = Scene::generate(&cat, 11).unwrap();
        let b = Scene::generate(&cat, 11).unwrap();
        assert_eq!(a.objects, b.objects);
        assert_eq!(a.tasks, b.tasks);
        assert_eq!(a.to_json().to_string(), b.to_json().to_string());
        let c = Scene::generate(&cat, 12).unwrap();
        assert_ne!(a.objects, c.objects);
    }

    #[test]
    fn piles_end_at_rest_on_the_table() {
        let cat = Catalogue::builtin();
        for seed in 0..4 {
            let scene = Scene::generate(&cat, seed).unwrap();
            assert!(scene.pile_report.settled, "seed {seed}: {:?}", scene.pile_report);
            assert!(scene.objects.len() >= 4, "seed {seed}: only {} objects", scene.objects.len());
            for o in &scene.objects {
                assert!(
                    over_table(o.pose.translation),
                    "seed {seed}: {} at {:?}",
                    o.class,
                    o.pose.translation
                );
                // Nothing sinks into the table.
                let bottom = cat.model(o.class).world_aabb(o.pose).mins.z;
                assert!(bottom > TABLE_TOP_Z - 0.005, "seed {seed}: {} bottom at {bottom}", o.class);
            }
            // At rest: rebuilt from the final poses, the pile stays put for half a second.
            let mut sim = Simulation::new();
            sim.add_static(&environment());
            let ids: Vec<_> =
                scene.objects.iter().map(|o| sim.add_object(cat.model(o.class), o.pose).unwrap()).collect();
            for _ in 0..120 {
                sim.step();
            }
            for (o, id) in scene.objects.iter().zip(ids) {
                let moved = (sim.pose(id).unwrap().translation - o.pose.translation).length();
                assert!(moved < 0.005, "seed {seed}: {} moved {moved} m", o.class);
            }
        }
    }

    #[test]
    fn objects_that_roll_out_of_the_pile_area_are_taken_off_the_table() {
        // Seed 100010 once left a pitcher at y = 0.495, in front of the shelf and outside the
        // heightmap; 100031 a mustard bottle that a rebuild set rolling to x = 0.92.
        let cat = Catalogue::builtin();
        for seed in [100010, 100031] {
            let scene = Scene::generate(&cat, seed).unwrap();
            assert!(scene.pile_report.left_pile >= 1, "seed {seed}: {:?}", scene.pile_report);
            assert!(scene.pile_report.settled, "seed {seed}: {:?}", scene.pile_report);
            for o in &scene.objects {
                let p = o.pose.translation;
                assert!(in_pile_area(p), "seed {seed}: {} at {p:?}", o.class);
            }
        }
        // The area is the heightmap's square over the table.
        assert!(in_pile_area(Vector::new(0.5, 0.0, 0.1)));
        assert!(!in_pile_area(Vector::new(0.435, 0.495, 0.07)));
        assert!(!in_pile_area(Vector::new(0.5, 0.0, -0.1)));
    }

    #[test]
    fn every_scene_has_valid_tasks() {
        let cat = Catalogue::builtin();
        for seed in 0..4 {
            let scene = Scene::generate(&cat, seed).unwrap();
            assert!(!scene.tasks.is_empty());
            for t in &scene.tasks {
                let target = scene.objects[t.target_index];
                assert_eq!(target.class, t.target_class);
                assert!(t.target_class.is_target());
                assert!(t.visible_fraction >= 0.95);
                let level_words = world::instruction::level_phrase(t.level, t.wording.level);
                assert!(t.prompt.contains(level_words) && t.prompt.contains(t.face.name()), "{}", t.prompt);
                let said = scene::task::phrase(t.wording, t.reference, t.target_class, t.level, t.face);
                assert_eq!(t.prompt, said);
            }
            let err = scene.task(scene.tasks.len()).unwrap_err();
            assert!(matches!(err, WorldError::TaskIndex { .. }));
        }
    }
}

mod camera {
    use super::*;

    /// Exact point-in-part test in the part's frame (cuboid, cylinder along y, convex hull).
    fn contains(shape: &parry3d::shape::SharedShape, q: Vector) -> bool {
        if let Some(c) = shape.as_cuboid() {
            return q.abs().cmple(c.half_extents).all();
        }
        if let Some(c) = shape.as_cylinder() {
            return q.y.abs() <= c.half_height && q.x * q.x + q.z * q.z <= c.radius * c.radius;
        }
        let hull = shape.as_convex_polyhedron().expect("built-in parts are cuboids, cylinders or hulls");
        let (points, adj) = (hull.points(), hull.vertices_adj_to_face());
        hull.faces()
            .iter()
            .all(|f| f.normal.dot(q - points[adj[f.first_vertex_or_edge as usize] as usize]) <= 0.0)
    }

    /// Reference camera: marches the world ray through continuous pixel `(u, v)` in 0.2 mm steps
    /// inside each part's bounding box and returns the nearest `(z-depth, segment)`.
    fn reference_cast(
        cat: &Catalogue,
        scene: &Scene,
        camera: &vision::CameraModel,
        u: f32,
        v: f32,
    ) -> (f32, u16) {
        let k = camera.intrinsics;
        let dir_cam = Vector::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        let origin = camera.camera_to_world.translation;
        let ray = Ray::new(origin, (camera.camera_to_world.rotation * dir_cam).normalize());
        let mut best = (f32::MAX, SEGMENT_BACKGROUND);
        for (i, o) in scene.objects.iter().enumerate() {
            for (pose, shape) in cat.model(o.class).parts_at(o.pose) {
                let aabb = shape.compute_aabb(&pose);
                let Some((t0, t1)) = aabb.clip_ray_parameters(&ray) else { continue };
                let mut t = t0.max(0.0);
                while t <= t1.min(best.0) {
                    if contains(shape, pose.inverse_transform_point(ray.point_at(t))) {
                        best = (t, segment_of_pile_object(i));
                        break;
                    }
                    t += 2e-4;
                }
            }
        }
        (best.0 / dir_cam.length(), best.1)
    }

    #[test]
    fn segmentation_agrees_with_an_independent_ray_cast() {
        let cat = Catalogue::builtin();
        let camera = pile_camera();
        let (mut checked, mut grazing) = (0, 0);
        for seed in [3, 4] {
            let scene = Scene::generate(&cat, seed).unwrap();
            let frame = scene.camera_frame(&cat);
            for v in (0..240).step_by(5) {
                for u in (0..320).step_by(5) {
                    let (uc, vc) = (u as f32 + 0.5, v as f32 + 0.5);
                    let (z, segment) = reference_cast(&cat, &scene, &camera, uc, vc);
                    // Marching decides silhouettes to its step: a pixel counts only when rays 0.05
                    // px away agree with it.
                    let stable = [(0.05, 0.0), (-0.05, 0.0), (0.0, 0.05), (0.0, -0.05)]
                        .iter()
                        .all(|(du, dv)| reference_cast(&cat, &scene, &camera, uc + du, vc + dv).1 == segment);
                    if !stable {
                        grazing += 1;
                        continue;
                    }
                    let idx = v * 320 + u;
                    assert_eq!(frame.segmentation[idx], segment, "seed {seed} pixel ({u},{v})");
                    if segment != SEGMENT_BACKGROUND {
                        // Marching finds the surface to within one 0.2 mm step.
                        assert!(
                            (frame.depth[idx] - z).abs() < 3e-4,
                            "pixel ({u},{v}): {} vs {z}",
                            frame.depth[idx]
                        );
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 5500 && grazing * 50 < checked, "{checked} checked, {grazing} on edges");
    }
}

/// An L-shaped prism `w` x `w` x `h` as OBJ: concave, so V-HACD splits it.
fn l_prism(w: f32, h: f32) -> String {
    use std::fmt::Write;
    let outline = [(0.0, 0.0), (w, 0.0), (w, 0.4 * w), (0.4 * w, 0.4 * w), (0.4 * w, w), (0.0, w)];
    let mut s = String::from("# L prism\no l\n");
    for z in [0.0, h] {
        for (x, y) in outline {
            writeln!(s, "v {x} {y} {z}").unwrap();
        }
    }
    s.push_str("f 6 5 4 3 2 1\nf 7 8 9 10 11 12\n");
    for i in 0..6 {
        let j = (i + 1) % 6;
        writeln!(s, "f {} {} {} {}", i + 1, j + 1, j + 7, i + 7).unwrap();
    }
    s
}

#[test]
fn a_scene_generates_with_a_mesh_model_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let obj_dir = dir.path().join("004_sugar_box");
    std::fs::create_dir(&obj_dir).unwrap();
    std::fs::write(obj_dir.join("textured_simple.obj"), l_prism(0.15, 0.08)).unwrap();
    let cat = Catalogue::with_ycb_dir(dir.path()).unwrap();
    assert!(cat.model(ObjectClass::SugarBox).source.ends_with("textured_simple.obj"));
    assert!(Scene::generate(&cat, 5).is_ok());
}
