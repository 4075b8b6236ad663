//! Candidate labels: shapes, determinism, and agreement with execution.

mod common;

use scene::Scene;
use simworld::label::{LabelParams, label_scene};
use world::Catalogue;

#[test]
fn labels_are_deterministic_and_complete() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 2).unwrap();
    let params = LabelParams { candidates: 12, execute_every: 6, realism: world::Realism::Ideal };
    let a = label_scene(&cat, &scene, 0, &params).unwrap();
    let b = label_scene(&cat, &scene, 0, &params).unwrap();
    assert_eq!(a.candidates, b.candidates);
    assert_eq!(a.candidates.len(), 12);
    assert_eq!(a.candidates.iter().filter(|c| c.executed.is_some()).count(), 2);
    assert_eq!(a.heightmap.heights.len(), 128 * 128);
    assert_eq!(
        a.mask.iter().filter(|&&m| m).count(),
        a.frame.segmentation.iter().filter(|&&s| s == 1 + scene.tasks[0].target_index as u16).count()
    );
    for c in &a.candidates {
        // Grasps are in the object frame: on the model's surface, within its bounding box.
        let bb = cat.model(scene.tasks[0].target_class).local_aabb;
        for g in [c.pick, c.place] {
            assert!(g.point.cmpge(bb.mins - 1e-3).all() && g.point.cmple(bb.maxs + 1e-3).all(), "{g:?}");
            assert!((g.normal.length() - 1.0).abs() < 1e-3);
        }
        // An executed success implies the cheap label allowed it for the carry.
        if let Some(e) = c.executed {
            assert!(!e.m2 || e.m1);
        }
    }
}

/// ReorientBot's labels of a sugar box lying alone, label up, at (0.5, 0.0): what geometry
/// decides is decided that way, and the labels keep their order (a whole plan needs both holds).
#[test]
fn reorientbot_labels_of_a_lone_box() {
    use math::{Pose, Rotation, Vector};
    use world::layout::{TABLE_TOP_Z, over_table};
    let cat = Catalogue::builtin();
    let pose = Pose::from_parts(
        Vector::new(0.5, 0.0, TABLE_TOP_Z + 0.02),
        Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2),
    );
    let scene = common::one_box(&cat, 41, pose);
    let params = LabelParams { candidates: 24, execute_every: 0, realism: world::Realism::Ideal };
    let labels = label_scene(&cat, &scene, 0, &params).unwrap();
    assert_eq!(labels.candidates.len(), 24);
    let (mut reorientable, mut facing_down) = (0, 0);
    for c in &labels.candidates {
        let rb = c.reorientbot;
        // The pick grasps lie on the face the camera sees, the box's top: reachable from above.
        assert!(rb.graspable, "{c:?}");
        // A pick grasp that faces the table once the box lies at the candidate has no hold there;
        // a place grasp facing the table where the box settled, no pick.
        let down = |g: &grasp::Grasp, at: &Pose| (at.rotation * g.normal).z < -0.5;
        if down(&c.pick, &c.pose) {
            facing_down += 1;
            assert!(!rb.placable && !rb.reorientable, "{c:?}");
        }
        if down(&c.place, &c.settled) || !over_table(c.settled.translation) {
            assert!(!rb.pickable, "{c:?}");
        }
        // A whole plan has both holds and a length; nothing else has a length.
        assert_eq!(rb.length.is_some(), rb.reorientable);
        if rb.reorientable {
            reorientable += 1;
            assert!(rb.graspable && rb.placable);
            assert!(rb.length.is_some_and(|l| l > 0.0 && l.is_finite()));
        }
    }
    // The candidates' rotations differ: some grasps face the table, some poses are carried to.
    assert!(facing_down > 0 && reorientable > 0, "{facing_down} facing down, {reorientable} reorientable");
}
