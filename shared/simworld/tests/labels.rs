//! Candidate labels: shapes, determinism, and agreement with execution.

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
