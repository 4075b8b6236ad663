//! Bad input is an error naming the value, never a panic; the same input gives the same pose.

use math::{Pose, Rotation, Vector};
use pose::{Estimator, PoseError};
use world::layout::{TABLE_TOP_Z, pile_camera, table_and_floor};
use world::{Catalogue, ObjectClass, RgbdFrame, SceneRenderer};

/// A cracker box lying on its back on the table, alone, and its mask.
fn frame() -> (world::ObjectModel, RgbdFrame, Vec<bool>) {
    let cat = Catalogue::builtin();
    let model = cat.model(ObjectClass::CrackerBox).clone();
    let pose = Pose::from_parts(
        Vector::new(0.48, -0.04, TABLE_TOP_Z + 0.03),
        Rotation::from_rotation_z(-0.7) * Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2),
    );
    let mut scene = SceneRenderer::new();
    scene.add_static(&table_and_floor());
    scene.add_object(&model, pose, 1, None);
    let frame = scene.render(&pile_camera());
    let mask = frame.segmentation.iter().map(|&s| s == 1).collect();
    (model, frame, mask)
}

#[test]
fn empty_mask_is_an_error() {
    let (model, f, mask) = frame();
    let empty = vec![false; mask.len()];
    let err = Estimator::new().estimate(&model, &f.rgb, &f.depth, &empty, &f.camera).unwrap_err();
    assert_eq!(err, PoseError::EmptyMask { pixels: 320 * 240 });
    assert!(err.to_string().contains("empty"), "{err}");
}

#[test]
fn buffers_of_the_wrong_size_are_errors() {
    let (model, f, mask) = frame();
    let e = Estimator::new();
    let err = e.estimate(&model, &f.rgb[..f.rgb.len() - 3], &f.depth, &mask, &f.camera).unwrap_err();
    assert_eq!(
        err,
        PoseError::BufferSize {
            buffer: "rgb",
            got: 3 * 320 * 240 - 3,
            expected: 3 * 320 * 240,
            width: 320,
            height: 240
        }
    );
    let err = e.estimate(&model, &f.rgb, &f.depth[1..], &mask, &f.camera).unwrap_err();
    assert!(matches!(err, PoseError::BufferSize { buffer: "depth", got: 76_799, .. }), "{err:?}");
    let err = e.estimate(&model, &f.rgb, &f.depth, &mask[..100], &f.camera).unwrap_err();
    assert!(err.to_string().contains("mask buffer has 100 elements"), "{err}");
}

#[test]
fn a_mask_without_depth_is_an_error() {
    let (model, f, mask) = frame();
    let no_depth = vec![0.0f32; f.depth.len()];
    let err = Estimator::new().estimate(&model, &f.rgb, &no_depth, &mask, &f.camera).unwrap_err();
    let masked = mask.iter().filter(|&&m| m).count();
    assert_eq!(err, PoseError::TooFewPoints { valid: 0, masked, required: 30 });
}

#[test]
fn no_pose_explains_a_box_below_its_support() {
    // The same box with the support raised 10 cm: every fit sinks into it, or is pushed out of
    // it and explains nothing.
    let (model, f, mask) = frame();
    let err = Estimator::new()
        .support_z(Some(TABLE_TOP_Z + 0.1))
        .estimate(&model, &f.rgb, &f.depth, &mask, &f.camera)
        .unwrap_err();
    assert!(matches!(err, PoseError::NoHypothesisConverged { .. }), "{err:?}");
}

#[test]
fn same_input_and_seed_give_the_same_pose() {
    let (model, f, mask) = frame();
    let run =
        |seed| Estimator::new().seed(seed).estimate(&model, &f.rgb, &f.depth, &mask, &f.camera).unwrap();
    let (a, b) = (run(3), run(3));
    assert_eq!(a, b);
    // Another seed draws other samples but finds the same pose (within a millimetre).
    let c = run(4);
    assert!((a.pose.translation - c.pose.translation).length() < 1e-3, "{a:?} {c:?}");
}
