//! Grasps sampled from rendered scenes, checked against the true geometry.

use std::f32::consts::FRAC_PI_2;

use grasp::{GraspError, GraspParams, PLACE_APPROACH_MIN_Y, mask_of_segment, pick_grasps, place_grasps};
use math::{Pose, Rotation, Vector};
use parry3d::query::Ray;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use world::layout::{TABLE_TOP_Z, pile_camera, table_and_floor};
use world::raycast::RayCaster;
use world::render::segment_of_pile_object;
use world::{Catalogue, Face, Level, ObjectClass, ObjectModel, RgbdFrame, SceneRenderer, Shelf};

/// `model` resting on the table at `(x, y)` with `rotation`: lifted so its lowest point touches
/// the table top.
fn on_table(model: &ObjectModel, rotation: Rotation, x: f32, y: f32) -> Pose {
    let lowest = model.world_aabb(Pose::from_rotation(rotation)).mins.z;
    Pose::from_parts(Vector::new(x, y, TABLE_TOP_Z - lowest), rotation)
}

/// The pile camera's frame of the table with `model` alone on it as pile object 0, and the
/// object's true mask.
fn render(model: &ObjectModel, pose: Pose) -> (RgbdFrame, Vec<bool>) {
    let mut renderer = SceneRenderer::new();
    renderer.add_static(&table_and_floor());
    renderer.add_object(model, pose, segment_of_pile_object(0), None);
    let frame = renderer.render(&pile_camera());
    let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(0));
    (frame, mask)
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Every candidate (a count no scene reaches).
fn all() -> GraspParams {
    GraspParams::default().count(usize::MAX)
}

/// Distance from `p` to the surface of `model` at `pose` (nearest part surface).
fn surface_distance(model: &ObjectModel, pose: Pose, p: Vector) -> f32 {
    model
        .parts_at(pose)
        .map(|(part_pose, shape)| shape.distance_to_point(&part_pose, p, false))
        .fold(f32::MAX, f32::min)
}

/// The first hit of the ray from `eye` along `dir` (unit) on `model` at `pose`: its distance
/// and the outward normal there.
fn first_hit(model: &ObjectModel, pose: Pose, eye: Vector, dir: Vector) -> Option<(f32, Vector)> {
    let mut best: Option<(f32, Vector)> = None;
    for (part_pose, shape) in model.parts_at(pose) {
        let ray = Ray::new(part_pose.inverse_transform_point(eye), part_pose.inverse_transform_vector(dir));
        if let Some((t, n)) = RayCaster::new(shape).cast(&ray, f32::MAX)
            && best.is_none_or(|(bt, _)| t < bt)
        {
            best = Some((t, part_pose.transform_vector(n)));
        }
    }
    best
}

/// The true outward normal where the ray from `eye` through `p` first hits `model` at `pose`.
fn true_normal(model: &ObjectModel, pose: Pose, eye: Vector, p: Vector) -> Vector {
    first_hit(model, pose, eye, (p - eye).normalize())
        .expect("the ray through a grasp point hits the object")
        .1
}

/// Whether `model` at `pose` lies on the line of sight from `eye` to `p`, before `p`.
fn hides(model: &ObjectModel, pose: Pose, eye: Vector, p: Vector) -> bool {
    first_hit(model, pose, eye, (p - eye).normalize()).is_some_and(|(t, _)| t < (p - eye).length() - 1e-3)
}

fn angle_deg(a: Vector, b: Vector) -> f32 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn flat_box_grasps_lie_inside_its_top_face() {
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::CrackerBox);
    // Label face down (local -y to world -z), yawed 0.4 rad: the top is local +y.
    let pose =
        on_table(model, Rotation::from_rotation_z(0.4) * Rotation::from_rotation_x(FRAC_PI_2), 0.52, 0.03);
    let top_z = model.world_aabb(pose).maxs.z;
    let (frame, mask) = render(model, pose);
    let grasps =
        pick_grasps(&frame.depth, &frame.camera, &mask, &GraspParams::default(), &mut rng(1)).unwrap();
    assert_eq!(grasps.len(), 32);
    let h = model.parts[0].shape.as_cuboid().unwrap().half_extents;
    for g in &grasps {
        assert!((g.point.z - top_z).abs() < 0.002, "{g:?} off the top z = {top_z}");
        assert!(angle_deg(g.normal, Vector::Z) < 10.0, "{g:?}");
        let q = pose.inverse_transform_point(g.point);
        let inside = (h.x - q.x.abs()).min(h.z - q.z.abs());
        assert!(inside >= 0.005, "{g:?} only {inside} m inside the face");
    }
    // Edges were removed: every candidate is inside, and the margin is at most a few pixels.
    let every = pick_grasps(&frame.depth, &frame.camera, &mask, &all(), &mut rng(1)).unwrap();
    let inner = every
        .iter()
        .map(|g| pose.inverse_transform_point(g.point))
        .map(|q| (h.x - q.x.abs()).min(h.z - q.z.abs()))
        .fold(f32::MAX, f32::min);
    assert!((0.005..0.02).contains(&inner), "closest candidate {inner} m from the boundary");
    // The mask also covers the box's visible sides, which give no candidates.
    assert!(every.len() < mask.iter().filter(|&&m| m).count());
}

#[test]
fn tilted_box_grasps_stay_on_flat_faces() {
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::CrackerBox);
    // Lying flat, then tilted 0.8 rad about world y: the top (local +y) and a narrow side
    // (local -x) both face the camera at about 45 deg.
    let rotation = Rotation::from_rotation_z(0.3)
        * Rotation::from_rotation_y(0.8)
        * Rotation::from_rotation_x(FRAC_PI_2);
    let pose = on_table(model, rotation, 0.5, -0.02);
    let (frame, mask) = render(model, pose);
    let h = model.parts[0].shape.as_cuboid().unwrap().half_extents.to_array();
    let grasps = pick_grasps(&frame.depth, &frame.camera, &mask, &all(), &mut rng(2)).unwrap();
    let mut per_face = [0usize; 6];
    for g in &grasps {
        let q = pose.inverse_transform_point(g.point).to_array();
        // The closest face: axis k, side sign(q_k).
        let k = (0..3).min_by(|&a, &b| (h[a] - q[a].abs()).total_cmp(&(h[b] - q[b].abs()))).unwrap();
        assert!((h[k] - q[k].abs()).abs() < 0.002, "{g:?} not on the box surface");
        let mut local = [0.0; 3];
        local[k] = q[k].signum();
        let face_normal = pose.transform_vector(Vector::from_array(local));
        assert!(angle_deg(g.normal, face_normal) < 10.0, "{g:?} vs face normal {face_normal}");
        let to_edges = (0..3).filter(|&j| j != k).map(|j| h[j] - q[j].abs()).fold(f32::MAX, f32::min);
        assert!(to_edges >= 0.004, "{g:?} {to_edges} m from the face's edges");
        per_face[2 * k + (q[k] > 0.0) as usize] += 1;
    }
    // Both visible faces carry candidates.
    let faces_used = per_face.iter().filter(|&&c| c >= 10).count();
    assert_eq!(faces_used, 2, "candidates per face {per_face:?}");
}

#[test]
fn multi_part_objects_get_grasps_on_their_surface() {
    let catalogue = Catalogue::builtin();
    let eye = pile_camera().camera_to_world.translation;
    let cases = [
        // The drill on its side (local +y up), yawed.
        (
            ObjectClass::PowerDrill,
            Rotation::from_rotation_z(-0.7) * Rotation::from_rotation_x(FRAC_PI_2),
            0.48,
            0.05,
        ),
        // The pitcher lying down with its handle up.
        (
            ObjectClass::PitcherBase,
            Rotation::from_rotation_z(0.5) * Rotation::from_rotation_y(-FRAC_PI_2),
            0.55,
            -0.04,
        ),
    ];
    for (class, rotation, x, y) in cases {
        let model = catalogue.model(class);
        let pose = on_table(model, rotation, x, y);
        let (frame, mask) = render(model, pose);
        let grasps =
            pick_grasps(&frame.depth, &frame.camera, &mask, &GraspParams::default().count(64), &mut rng(3))
                .unwrap_or_else(|e| panic!("{class}: {e}"));
        assert_eq!(grasps.len(), 64, "{class}");
        for g in &grasps {
            let d = surface_distance(model, pose, g.point);
            assert!(d < 0.002, "{class}: {g:?} {d} m off the surface");
            let n = true_normal(model, pose, eye, g.point);
            let a = angle_deg(g.normal, n);
            assert!(a < 15.0, "{class}: {g:?} normal {a} deg from the true {n}");
        }
    }
}

#[test]
fn same_seed_same_grasps() {
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::SugarBox);
    let pose =
        on_table(model, Rotation::from_rotation_z(1.1) * Rotation::from_rotation_x(FRAC_PI_2), 0.45, 0.0);
    let (frame, mask) = render(model, pose);
    let params = GraspParams::default().count(16);
    let sample = |seed| pick_grasps(&frame.depth, &frame.camera, &mask, &params, &mut rng(seed)).unwrap();
    let a = sample(7);
    assert_eq!(a, sample(7));
    assert_ne!(a, sample(8));
    // Distinct pixels: no grasp drawn twice.
    for (i, g) in a.iter().enumerate() {
        assert!(a[..i].iter().all(|o| o.point != g.point));
    }
}

#[test]
fn place_grasps_face_the_shelf_front() {
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::SugarBox);
    let placement =
        Shelf::empty().find_placement(&catalogue, ObjectClass::SugarBox, Level::Middle, Face::Front).unwrap();
    let grasps = place_grasps(model, &placement, &GraspParams::default(), &mut rng(4)).unwrap();
    assert_eq!(grasps.len(), 32);
    let h = model.parts[0].shape.as_cuboid().unwrap().half_extents;
    for g in &grasps {
        // Object frame: on the label face (-y), normal -y, inside its edges.
        assert!((g.point.y + h.y).abs() < 0.001, "{g:?} not on the label face");
        assert!(angle_deg(g.normal, -Vector::Y) < 5.0, "{g:?}");
        assert!(g.point.x.abs() < h.x - 0.004 && g.point.z.abs() < h.z - 0.004, "{g:?} near an edge");
        // World frame: on the placed object's surface, approached through the shelf front.
        let w = g.transformed(&placement);
        assert!(surface_distance(model, placement, w.point) < 0.002, "{w:?}");
        assert!(w.approach().y >= PLACE_APPROACH_MIN_Y, "{w:?}");
    }
    // Same seed, same grasps; they are the object's, not the placement's: a placement facing
    // right gives grasps on a different face of the object.
    assert_eq!(grasps, place_grasps(model, &placement, &GraspParams::default(), &mut rng(4)).unwrap());
    let right =
        Shelf::empty().find_placement(&catalogue, ObjectClass::SugarBox, Level::Top, Face::Right).unwrap();
    let side = place_grasps(model, &right, &GraspParams::default(), &mut rng(4)).unwrap();
    assert!(!side.is_empty());
    for g in &side {
        let w = g.transformed(&right);
        assert!(surface_distance(model, right, w.point) < 0.002 && w.approach().y >= PLACE_APPROACH_MIN_Y);
        assert!(angle_deg(g.normal, -Vector::Y) > 45.0, "{g:?} on the label face though it faces right");
    }
}

#[test]
fn errors_say_what_is_wrong() {
    let camera = pile_camera();
    let n = 320 * 240;
    let depth = vec![0.6f32; n];
    let params = GraspParams::default();
    let err = pick_grasps(&depth, &camera, &vec![false; n], &params, &mut rng(0)).unwrap_err();
    assert_eq!(err, GraspError::EmptyMask { pixels: n });
    assert!(err.to_string().contains("selects none"), "{err}");

    let err = pick_grasps(&depth[..n - 1], &camera, &vec![true; n], &params, &mut rng(0)).unwrap_err();
    assert_eq!(
        err,
        GraspError::BufferSize { buffer: "depth image", got: n - 1, expected: n, width: 320, height: 240 }
    );
    assert!(err.to_string().contains(&format!("{}", n - 1)), "{err}");
    let err = pick_grasps(&depth, &camera, &[true; 10], &params, &mut rng(0)).unwrap_err();
    assert!(matches!(err, GraspError::BufferSize { buffer: "mask", got: 10, .. }), "{err}");

    // A 4 x 4 patch is all edge and dilation: no candidate, and the counts are reported.
    let mask: Vec<bool> =
        (0..n).map(|i| (100..104).contains(&(i % 320)) && (50..54).contains(&(i / 320))).collect();
    let err = pick_grasps(&depth, &camera, &mask, &params, &mut rng(0)).unwrap_err();
    assert!(
        matches!(err, GraspError::NoCandidates { mask_pixels: 16, edge_pixels: 12, dilation: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("16 pixels 12 are edges"), "{err}");
    // With no dilation the 2 x 2 inside survives.
    let grasps = pick_grasps(&depth, &camera, &mask, &params.dilation(0), &mut rng(0)).unwrap();
    assert_eq!(grasps.len(), 4);
    // A masked region with no depth has no normals: all edges.
    let err = pick_grasps(&vec![0.0; n], &camera, &mask, &params.dilation(0), &mut rng(0)).unwrap_err();
    assert!(matches!(err, GraspError::NoCandidates { edge_pixels: 16, .. }), "{err}");
}

/// Pick candidates on `frame`'s depth through the camera's noise (the realistic world's sensor
/// model, seeded) with `params`, with the largest angle of their normals from `face`.
fn noisy_candidates(frame: &RgbdFrame, mask: &[bool], params: &GraspParams, face: Vector) -> (usize, f32) {
    let (mut rgb, mut depth) = (frame.rgb.clone(), frame.depth.clone());
    world::sensor::SensorModel::STRUCTURED_LIGHT
        .apply(&frame.camera.intrinsics, &mut rgb, &mut depth, &mut rng(11))
        .unwrap();
    let grasps =
        pick_grasps(&depth, &frame.camera, mask, &params.count(usize::MAX), &mut rng(1)).unwrap_or_default();
    let worst = grasps.iter().map(|g| angle_deg(g.normal, face)).fold(0.0, f32::max);
    (grasps.len(), worst)
}

#[test]
fn a_face_seen_through_the_cameras_noise_keeps_its_candidates() {
    // The cracker box lying on its back, tilted 0.7 rad: its top faces the camera at 40 deg,
    // where the camera's noise grows. With the thresholds of exact depth on the smoothed noisy
    // depth (0.5, and a crease at 20 deg), that noise marks most of the face as edges; with the
    // camera's defaults most of it stays a face, and the candidates' normals stay the face's.
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::CrackerBox);
    let pose =
        on_table(model, Rotation::from_rotation_y(0.7) * Rotation::from_rotation_x(FRAC_PI_2), 0.5, 0.0);
    let (frame, mask) = render(model, pose);
    let pixels = mask.iter().filter(|&&m| m).count();
    let top = pose.rotation * Vector::Y;
    let strict =
        GraspParams { smoothed_edge_threshold: 0.5, crease_turn_deg: 20.0, ..GraspParams::default() };
    let (strict_n, _) = noisy_candidates(&frame, &mask, &strict, top);
    let (n, worst) = noisy_candidates(&frame, &mask, &GraspParams::default(), top);
    assert!(n > pixels / 4, "{n} candidates of {pixels} mask pixels");
    assert!(n > 2 * strict_n, "{n} candidates against {strict_n} with exact depth's thresholds");
    assert!(worst < 20.0, "a candidate's normal is {worst} deg off the face's");
}

#[test]
fn grasps_on_the_model_lie_on_it_where_the_camera_saw_it() {
    let catalogue = Catalogue::builtin();
    let model = catalogue.model(ObjectClass::CrackerBox);
    let truth =
        on_table(model, Rotation::from_rotation_z(0.4) * Rotation::from_rotation_x(FRAC_PI_2), 0.52, 0.03);
    // A can held over one end of the box hides that part of its top from the camera.
    let can = catalogue.model(ObjectClass::TomatoSoupCan);
    let top_z = model.world_aabb(truth).maxs.z;
    let can_pose = Pose::from_translation(Vector::new(0.52 + 0.06, 0.03, top_z + 0.08));
    let mut renderer = SceneRenderer::new();
    renderer.add_static(&table_and_floor());
    renderer.add_object(model, truth, segment_of_pile_object(0), None);
    renderer.add_object(can, can_pose, segment_of_pile_object(1), None);
    let frame = renderer.render(&pile_camera());
    // The estimate is off by a few millimetres, as a fitted pose is.
    let estimate = Pose::from_parts(truth.translation + Vector::new(0.004, -0.003, 0.002), truth.rotation);

    let grasps =
        grasp::pick_grasps_on_model(&frame.depth, &frame.camera, model, &estimate, &all(), &mut rng(5))
            .unwrap();
    assert!(grasps.len() > 50, "{} grasps", grasps.len());
    let eye = frame.camera.camera_to_world.translation;
    for g in &grasps {
        // On the model where the robot believes it is, with the model's own normal.
        let d = surface_distance(model, estimate, g.point);
        assert!(d < 0.001, "{g:?} {d} m off the estimated model");
        assert!(angle_deg(g.normal, Vector::Z) < 1.0, "{g:?} is not on the box's top");
        // Nowhere the can hides from the camera.
        assert!(!hides(can, can_pose, eye, g.point), "{g:?} lies where the camera saw the can");
    }
    // Without the can the same model's grasps reach under it: the depth test took those out.
    let (bare, _) = render(model, truth);
    let unhidden =
        grasp::pick_grasps_on_model(&bare.depth, &bare.camera, model, &estimate, &all(), &mut rng(5))
            .unwrap();
    assert!(unhidden.len() > grasps.len());
    assert!(unhidden.iter().any(|g| hides(can, can_pose, eye, g.point)));

    // A model where the camera sees only the table is not grasped.
    let (empty, _) =
        render(catalogue.model(ObjectClass::SugarBox), on_table(model, Rotation::IDENTITY, 0.2, -0.2));
    let lifted = Pose::from_parts(truth.translation + Vector::new(0.0, 0.0, 0.05), truth.rotation);
    let err = grasp::pick_grasps_on_model(&empty.depth, &empty.camera, model, &lifted, &all(), &mut rng(5))
        .unwrap_err();
    assert!(
        matches!(err, GraspError::ModelNotSeen { class: ObjectClass::CrackerBox, covered } if covered > 0),
        "{err}"
    );
    assert!(err.to_string().contains("cracker"), "{err}");
}
