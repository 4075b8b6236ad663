//! World-level invariants: camera, heightmap, placements, mesh loading, bad input.

use math::{Pose, Rotation, Vector};
use parry3d::query;
use vision::{HeightmapGrid, heightmap_from_depth};
use world::layout::{TABLE_TOP_Z, pile_camera, table_and_floor};
use world::render::{SEGMENT_BACKGROUND, segment_of_pile_object};
use world::shelf::{CLEARANCE, shelf_parts};
use world::{Catalogue, Face, Level, ObjectClass, PlacedObject, SceneRenderer, Shelf, WorldError};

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
