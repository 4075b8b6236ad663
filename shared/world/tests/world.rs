//! World-level invariants: piles, camera, heightmap, placements, mesh loading, bad input.

use math::{Pose, Rotation, Vector};
use parry3d::query::{self, Ray};
use vision::{HeightmapGrid, heightmap_from_depth};
use world::layout::{TABLE_TOP_Z, environment, in_pile_area, over_table, pile_camera, table_and_floor};
use world::render::{SEGMENT_BACKGROUND, segment_of_pile_object};
use world::shelf::{CLEARANCE, shelf_parts};
use world::{
    Catalogue, Face, Level, ObjectClass, PlacedObject, Scene, SceneRenderer, Shelf, Simulation, WorldError,
};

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
                assert!(
                    t.prompt.contains(t.level.name()) && t.prompt.contains(t.face.name()),
                    "{}",
                    t.prompt
                );
            }
            let err = scene.task(scene.tasks.len()).unwrap_err();
            assert!(matches!(err, WorldError::TaskIndex { .. }));
        }
    }
}

mod camera {
    use super::*;

    fn box_scene(pose: Pose) -> (Catalogue, SceneRenderer) {
        let cat = Catalogue::builtin();
        let mut r = SceneRenderer::new();
        r.add_static(&table_and_floor());
        r.add_object(cat.model(ObjectClass::CrackerBox), pose, segment_of_pile_object(0), None);
        (cat, r)
    }

    #[test]
    fn bare_table_depth_is_the_analytic_distance() {
        let mut r = SceneRenderer::new();
        r.add_static(&table_and_floor());
        let camera = pile_camera();
        let frame = r.render(&camera);
        // Looking straight down, z-depth to the table top is 0.7 - 0.025 for every table pixel.
        let expected = camera.camera_to_world.translation.z - TABLE_TOP_Z;
        for (i, d) in frame.depth.iter().enumerate() {
            assert!((d - expected).abs() < 1e-5, "pixel {i}: {d} vs {expected}");
        }
        assert!(frame.segmentation.iter().all(|&s| s == SEGMENT_BACKGROUND));
    }

    #[test]
    fn box_top_depth_and_mask() {
        let top = TABLE_TOP_Z + 0.21;
        let pose = Pose::from_parts(Vector::new(0.5, 0.0, top - 0.105), Rotation::from_rotation_z(0.3));
        let (_, r) = box_scene(pose);
        let camera = pile_camera();
        let frame = r.render(&camera);
        let centre = 120 * 320 + 160;
        assert!((frame.depth[centre] - (0.7 - top)).abs() < 1e-5);
        assert_eq!(frame.segmentation[centre], segment_of_pile_object(0));
        // Top face area 0.158 x 0.060 m at 0.465 m: (f / z)^2 * area pixels.
        let f = camera.intrinsics.fy;
        let expected = (f / (0.7 - top)).powi(2) * 0.158 * 0.060;
        let seen = frame.segmentation.iter().filter(|&&s| s == 1).count() as f32;
        assert!(seen >= expected * 0.98, "{seen} pixels, top face alone {expected}");
    }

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

    #[test]
    fn render_into_checks_buffer_sizes() {
        let (_, r) = box_scene(Pose::from_translation(Vector::new(0.5, 0.0, 0.2)));
        let (mut rgb, mut depth, mut seg) = (vec![0u8; 10], vec![0f32; 76800], vec![0u16; 76800]);
        let out = world::RgbdFrameMut { rgb: &mut rgb, depth: &mut depth, segmentation: &mut seg };
        let err = r.render_into(&pile_camera(), out).unwrap_err();
        assert!(err.to_string().contains("rgb buffer holds 10 elements"), "{err}");
    }

    #[test]
    fn heightmap_has_the_box_top_height() {
        let height = 0.21;
        let pose = Pose::from_translation(Vector::new(0.47, 0.05, TABLE_TOP_Z + 0.5 * height));
        let (_, r) = box_scene(pose);
        let camera = pile_camera();
        let frame = r.render(&camera);
        let grid = HeightmapGrid::pile();
        let map = heightmap_from_depth(&frame.depth, &camera, &grid).unwrap();
        // Cells well inside the top face (0.158 x 0.060) read the box height within 2 mm.
        let mut inside = 0;
        for row in 0..grid.rows {
            for col in 0..grid.cols {
                let [x, y] = grid.cell_center(row, col);
                let (dx, dy) = (x - 0.47, y - 0.05);
                if dx.abs() < 0.079 - 0.006 && dy.abs() < 0.030 - 0.006 {
                    let h = map.at(row, col);
                    assert!((h - height).abs() < 0.002, "cell ({row},{col}): {h}");
                    inside += 1;
                } else if dx.abs() > 0.079 + 0.05 || dy.abs() > 0.030 + 0.05 {
                    // Far from the box: the table, height 0.
                    assert!(map.at(row, col).abs() < 1e-4);
                }
            }
        }
        assert!(inside > 100, "{inside} cells inside the top face");
    }
}

mod placement {
    use super::*;

    #[test]
    fn placements_are_free_inside_and_facing() {
        let cat = Catalogue::builtin();
        let mut shelf = Shelf::empty();
        let plates = shelf_parts();
        for class in ObjectClass::TARGETS {
            for level in Level::ALL {
                for face in Face::ALL {
                    let before: Vec<PlacedObject> = shelf.objects().copied().collect();
                    let Ok(pose) = shelf.place(&cat, class, level, face) else {
                        // The compartment may be full by now; an empty one must fit it.
                        assert!(
                            Shelf::empty().find_placement(&cat, class, level, face).is_ok(),
                            "{class} {level} {face}"
                        );
                        continue;
                    };
                    let model = cat.model(class);
                    let aabb = model.world_aabb(pose);
                    let room = level.interior();
                    assert!(
                        aabb.mins.x >= room.mins.x && aabb.maxs.x <= room.maxs.x,
                        "{class} {level} {face}"
                    );
                    assert!(
                        aabb.mins.y >= room.mins.y && aabb.maxs.y <= room.maxs.y,
                        "{class} {level} {face}"
                    );
                    assert!(
                        aabb.mins.z >= room.mins.z && aabb.maxs.z <= room.maxs.z,
                        "{class} {level} {face}"
                    );
                    let facing = pose.rotation * world::catalogue::FRONT;
                    assert!(facing.dot(face.direction()) > 0.9999, "{class} {face}: {facing:?}");
                    // Upright: the object's z stays world z.
                    assert!((pose.rotation * Vector::Z).z > 0.9999);
                    for (part_pose, part) in model.parts_at(pose) {
                        for p in &plates {
                            let hit = query::intersection_test(
                                &part_pose,
                                part.as_ref(),
                                &p.pose,
                                p.shape.as_ref(),
                            );
                            assert!(!hit.unwrap().intersecting, "{class} {level} {face} hits {}", p.name);
                        }
                        for o in &before {
                            for (other_pose, other) in cat.model(o.class).parts_at(o.pose) {
                                let d =
                                    query::distance(&part_pose, part.as_ref(), &other_pose, other.as_ref())
                                        .unwrap();
                                assert!(
                                    d.distance >= CLEARANCE - 1e-4,
                                    "{class} {level} {face} near {}",
                                    o.class
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(shelf.objects().count() >= 30);
    }

    #[test]
    fn placements_are_where_the_arm_reaches_and_the_far_corners_are_not() {
        let cat = Catalogue::builtin();
        let shelf = Shelf::empty();
        let model = cat.model(ObjectClass::SugarBox);
        let at = |level: Level, x: f32, y: f32| {
            Pose::from_parts(
                Vector::new(x, y, level.floor_z() + model.rest_height() + 0.001),
                Rotation::IDENTITY,
            )
        };
        // Free, but the arm cannot insert there: the back-left corners of the middle and top
        // compartments, with the box turned to face left.
        let left = Rotation::from_rotation_z(Face::Left.yaw());
        for level in [Level::Middle, Level::Top] {
            let corner =
                Pose::from_parts(Vector::new(-0.271, 0.771, at(level, 0.0, 0.0).translation.z), left);
            assert!(shelf.is_free(model, corner), "{level}");
            assert!(!shelf.reachable(model, corner), "{level}");
            let pose = shelf.find_placement(&cat, ObjectClass::SugarBox, level, Face::Left).unwrap();
            assert!((pose.translation - corner.translation).length() > 0.05, "{level}: {pose:?}");
        }
        // The search skips such spots.
        for level in Level::ALL {
            for face in Face::ALL {
                let pose = shelf.find_placement(&cat, ObjectClass::SugarBox, level, face).unwrap();
                assert!(shelf.reachable(model, pose), "{level} {face}: {pose:?}");
            }
        }
    }

    #[test]
    fn a_spot_behind_an_object_at_the_front_has_no_lane_in_and_is_not_chosen() {
        let cat = Catalogue::builtin();
        let on_floor = |class: ObjectClass, x: f32, y: f32| {
            let z = Level::Bottom.floor_z() + cat.model(class).rest_height() + 0.001;
            Pose::from_parts(Vector::new(x, y, z), Rotation::IDENTITY)
        };
        let block = PlacedObject {
            class: ObjectClass::WoodBlock,
            pose: on_floor(ObjectClass::WoodBlock, -0.24, 0.63),
        };
        let shelf = Shelf::with_objects(&cat, &[block]);
        let model = cat.model(ObjectClass::SugarBox);
        // The search starts at the left, at the back: right behind the block.
        let behind = on_floor(ObjectClass::SugarBox, -0.24, 0.77);
        assert!(shelf.is_free(model, behind));
        assert!(!shelf.lane_is_free(model, behind));
        let beside = on_floor(ObjectClass::SugarBox, 0.0, 0.77);
        assert!(shelf.is_free(model, beside) && shelf.lane_is_free(model, beside));
        for face in Face::ALL {
            let pose = shelf.find_placement(&cat, ObjectClass::SugarBox, Level::Bottom, face).unwrap();
            assert!(shelf.lane_is_free(model, pose), "{face}: {pose:?}");
        }
    }

    #[test]
    fn a_full_compartment_says_so() {
        let cat = Catalogue::builtin();
        let mut shelf = Shelf::empty();
        let mut placed = 0;
        loop {
            match shelf.place(&cat, ObjectClass::WoodBlock, Level::Top, Face::Front) {
                Ok(_) => placed += 1,
                Err(e) => {
                    assert!(e.to_string().contains("036_wood_block on the top shelf facing front"), "{e}");
                    break;
                }
            }
            assert!(placed < 100);
        }
        // 0.60 x 0.25 m holds 5 x 2 wood blocks of 0.085 m with 1 cm gaps.
        assert!(placed >= 8, "{placed}");
    }
}

mod meshes {
    use super::*;
    use std::fmt::Write;

    /// An L-shaped prism (concave), `w` wide, extruded `h` along z, as OBJ text.
    fn l_prism(w: f32, h: f32) -> String {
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
    fn ycb_dir_meshes_replace_builtin_shapes() {
        let dir = tempfile::tempdir().unwrap();
        let obj_dir = dir.path().join("004_sugar_box");
        std::fs::create_dir(&obj_dir).unwrap();
        std::fs::write(obj_dir.join("textured_simple.obj"), l_prism(0.15, 0.08)).unwrap();
        let cat = Catalogue::with_ycb_dir(dir.path()).unwrap();
        let model = cat.model(ObjectClass::SugarBox);
        assert!(model.source.ends_with("textured_simple.obj"));
        assert!(model.parts.len() >= 2, "a concave L needs at least two convex parts");
        let e = model.local_aabb.extents();
        assert!(
            (e.x - 0.15).abs() < 0.005 && (e.y - 0.15).abs() < 0.005 && (e.z - 0.08).abs() < 0.005,
            "{e:?}"
        );
        // Still the catalogue mass; other objects keep their built-in shapes.
        let mass: f32 = model.parts.iter().map(|p| p.shape.mass_properties(model.density()).mass()).sum();
        assert!((mass - 0.514).abs() < 1e-3);
        assert_eq!(cat.model(ObjectClass::CrackerBox).source, "builtin");
        // The world runs on it: a scene generates with the mesh model in it.
        assert!(Scene::generate(&cat, 5).is_ok());
    }

    #[test]
    fn bad_meshes_and_dirs_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let obj_dir = dir.path().join("003_cracker_box");
        std::fs::create_dir(&obj_dir).unwrap();
        let file = obj_dir.join("textured_simple.obj");

        std::fs::write(&file, "v 0 0 0\nv 1 0 0\nv 0 one 0\nf 1 2 3\n").unwrap();
        let err = Catalogue::with_ycb_dir(dir.path()).err().unwrap().to_string();
        assert!(err.contains("003_cracker_box") && err.contains("textured_simple.obj:3"), "{err}");

        std::fs::write(&file, "").unwrap();
        let err = Catalogue::with_ycb_dir(dir.path()).err().unwrap().to_string();
        assert!(err.contains("no vertices"), "{err}");

        let missing = dir.path().join("nope");
        let err = Catalogue::with_ycb_dir(&missing).err().unwrap();
        assert!(matches!(err, WorldError::YcbDir { .. }) && err.to_string().contains("nope"), "{err}");

        let empty = tempfile::tempdir().unwrap();
        let err = Catalogue::with_ycb_dir(empty.path()).err().unwrap();
        assert!(matches!(err, WorldError::YcbDirEmpty { .. }), "{err}");
    }

    #[test]
    fn unknown_object_names_list_the_known_ones() {
        let err = "banana".parse::<ObjectClass>().unwrap_err().to_string();
        assert!(err.contains("unknown object \"banana\"") && err.contains("036_wood_block"), "{err}");
    }
}
