//! Outcome metrics: model points, the nearest-neighbour AUC of ReorientBot, and facing error.
//!
//! `AUC = (1/T) * integral_0^T acc(t) dt` with `acc(t)` the fraction of model points whose
//! nearest neighbour at the target pose is closer than `t`, over `T = 0.1 m`; for distances `d_k`
//! this is exactly `mean_k max(0, 1 - d_k / T)`. A pose succeeds when `AUC > 0.9` (a mean
//! distance under about 1 cm). Nearest neighbours (not point-to-same-point distances) make the
//! measure blind to symmetries, so facing is measured separately: the angle between the label
//! face's horizontal direction and the commanded one.

use math::{Pose, Vector};
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use world::ObjectModel;
use world::catalogue::FRONT;
use world::raycast::RayCaster;

/// Upper threshold of the accuracy curve, m.
pub const AUC_MAX_THRESHOLD: f32 = 0.1;
/// A final pose matches when its AUC exceeds this.
pub const AUC_SUCCESS: f32 = 0.9;
/// The label must face within this of the commanded direction, degrees.
pub const FACING_TOLERANCE_DEG: f32 = 20.0;

/// Points on the object's outer surface (object frame): rays from a Fibonacci sphere of `n`
/// directions around the bounding box, cast toward its centre, first hit on any part.
pub fn model_points(model: &ObjectModel, n: usize) -> Vec<Vector> {
    let casters: Vec<(Pose, RayCaster)> =
        model.parts.iter().map(|p| (p.pose, RayCaster::new(&p.shape))).collect();
    let centre = model.local_aabb.center();
    let radius = model.bounding_radius() + 0.05;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .filter_map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f32;
            let dir = Vector::new(r * a.cos(), r * a.sin(), z);
            let ray = Ray::new(centre + dir * radius, -dir);
            casters
                .iter()
                .filter_map(|(pose, c)| c.cast(&ray.inverse_transform_by(pose), 2.0 * radius).map(|(t, _)| t))
                .min_by(f32::total_cmp)
                .map(|t| ray.point_at(t))
        })
        .collect()
}

/// The nearest-neighbour AUC of `model` at `actual` against `target`. Each model point's
/// nearest neighbour is taken on the object's surface at the target pose itself (parry's
/// point projection on the parts) rather than among sampled points, so a perfect pose scores 1
/// however sparse the points are.
pub fn pose_auc(model: &ObjectModel, points: &[Vector], actual: &Pose, target: &Pose) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    let parts: Vec<(Pose, &SharedShape)> = model.parts_at(*target).collect();
    let sum: f32 = points
        .iter()
        .map(|p| {
            let q = actual.transform_point(*p);
            let d = parts
                .iter()
                .map(|(pose, shape)| shape.distance_to_point(pose, q, false))
                .fold(f32::MAX, f32::min);
            (1.0 - d / AUC_MAX_THRESHOLD).max(0.0)
        })
        .sum();
    sum / points.len() as f32
}

/// Angle between the label face's horizontal direction at `pose` and `commanded`, degrees
/// (180 when the label points straight up or down).
pub fn facing_error_deg(pose: &Pose, commanded: Vector) -> f32 {
    let f = pose.rotation * FRONT;
    let h = Vector::new(f.x, f.y, 0.0);
    if h.length() < 1e-3 {
        return 180.0;
    }
    h.normalize().dot(commanded.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use math::Rotation;
    use world::{Catalogue, Face, ObjectClass};

    #[test]
    fn model_points_lie_on_the_surface() {
        let cat = Catalogue::builtin();
        let m = cat.model(ObjectClass::CrackerBox);
        let pts = model_points(m, 400);
        assert!(pts.len() > 390);
        let h = m.local_aabb.half_extents();
        for p in pts {
            // On a face of the 0.158 x 0.060 x 0.210 box.
            let on = (p.x.abs() - h.x).abs() < 1e-4
                || (p.y.abs() - h.y).abs() < 1e-4
                || (p.z.abs() - h.z).abs() < 1e-4;
            assert!(on && p.abs().cmple(h + 1e-4).all(), "{p:?}");
        }
    }

    #[test]
    fn auc_is_one_at_the_target_and_falls_with_distance() {
        let cat = Catalogue::builtin();
        let m = cat.model(ObjectClass::SugarBox);
        let pts = model_points(m, 300);
        let target = Pose::from_translation(Vector::new(0.1, 0.7, 0.4));
        assert!((pose_auc(m, &pts, &target, &target) - 1.0).abs() < 1e-6);
        // Shifted 5 mm: every distance is at most 5 mm, AUC >= 0.95.
        let near = Pose::from_translation(target.translation + Vector::new(0.005, 0.0, 0.0));
        assert!(pose_auc(m, &pts, &near, &target) > 0.95);
        // Shifted 5 cm: a failure.
        let far = Pose::from_translation(target.translation + Vector::new(0.05, 0.0, 0.0));
        assert!(pose_auc(m, &pts, &far, &target) < AUC_SUCCESS);
        // A box turned 180 deg about z is the same point set (symmetry) ...
        let turned = Pose::from_parts(target.translation, Rotation::from_rotation_z(std::f32::consts::PI));
        assert!(pose_auc(m, &pts, &turned, &target) > 0.99);
        // ... but its label faces the other way.
        assert!((facing_error_deg(&turned, Face::Front.direction()) - 180.0).abs() < 1e-3);
        assert!(facing_error_deg(&target, Face::Front.direction()) < 1e-3);
    }
}
