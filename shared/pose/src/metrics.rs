//! Pose errors that respect the objects' symmetries, for tests and evaluation.
//!
//! A symmetry here is a rotation that maps the coloured shape onto itself, so that no image can
//! tell the two poses apart. For the built-in catalogue: a box with its label on one face looks
//! the same turned half about the label's normal (object y); a can (a cylinder along z) is
//! taken as symmetric about its axis, the label stripe being too small to count on; the other
//! objects (bottles with off-centre caps, the pitcher with its handle and label, the drill) have
//! no symmetry.

use std::f32::consts::PI;

use math::{Pose, Rotation, Vector, rotation_angle_between};
use world::ObjectClass;

use crate::ModelTemplate;

/// Model samples used for the surface distance.
const SURFACE_SAMPLES: usize = 500;

/// Which poses of an object look the same.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Symmetry {
    /// Every rotation can be told apart.
    None,
    /// A half turn about this object-frame axis maps the object onto itself.
    HalfTurn(Vector),
    /// Any rotation about this object-frame axis, and a half turn across it.
    Axial(Vector),
}

/// The symmetry of a built-in catalogue object.
pub fn symmetry(class: ObjectClass) -> Symmetry {
    use ObjectClass as C;
    match class {
        C::CrackerBox | C::SugarBox | C::PuddingBox | C::GelatinBox | C::PottedMeatCan | C::WoodBlock => {
            Symmetry::HalfTurn(Vector::Y)
        }
        C::TomatoSoupCan | C::TunaFishCan => Symmetry::Axial(Vector::Z),
        C::MustardBottle | C::PitcherBase | C::BleachCleanser | C::PowerDrill => Symmetry::None,
    }
}

/// Rotation error in radians, in [0, pi], modulo the class's symmetry: the smallest angle
/// between the estimate and a rotation that looks like the truth; for an axial object, the
/// angle between the axes (either way round).
pub fn rotation_error(class: ObjectClass, truth: Rotation, estimate: Rotation) -> f32 {
    match symmetry(class) {
        Symmetry::None => rotation_angle_between(truth, estimate),
        Symmetry::HalfTurn(axis) => rotation_angle_between(truth, estimate)
            .min(rotation_angle_between(truth * Rotation::from_axis_angle(axis, PI), estimate)),
        Symmetry::Axial(axis) => (truth * axis).dot(estimate * axis).abs().min(1.0).acos(),
    }
}

/// Distance between the object-frame origins (bounding-box centres), m.
pub fn position_error(truth: &Pose, estimate: &Pose) -> f32 {
    (truth.translation - estimate.translation).length()
}

/// Mean distance between the model's surface at the true pose and at the estimate, m (ADD);
/// the smallest over the symmetric equivalents of the truth, and for an axial object the mean
/// distance to the closest estimated surface point (ADD-S).
pub fn mean_surface_distance(template: &ModelTemplate, truth: &Pose, estimate: &Pose) -> f32 {
    let points = &template.points()[..template.points().len().min(SURFACE_SAMPLES)];
    if points.is_empty() {
        return 0.0;
    }
    let add = |truth: &Pose| {
        points.iter().map(|&p| (truth.transform_point(p) - estimate.transform_point(p)).length()).sum::<f32>()
            / points.len() as f32
    };
    match symmetry(template.model().class) {
        Symmetry::None => add(truth),
        Symmetry::HalfTurn(axis) => add(truth).min(add(&(*truth * Rotation::from_axis_angle(axis, PI)))),
        Symmetry::Axial(_) => {
            let estimated: Vec<Vector> = points.iter().map(|&p| estimate.transform_point(p)).collect();
            points
                .iter()
                .map(|&p| {
                    let x = truth.transform_point(p);
                    estimated.iter().map(|&q| (x - q).length_squared()).fold(f32::INFINITY, f32::min).sqrt()
                })
                .sum::<f32>()
                / points.len() as f32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::Catalogue;

    #[test]
    fn symmetric_equivalents_have_no_error() {
        let truth = Rotation::from_rotation_x(0.4) * Rotation::from_rotation_z(1.1);
        let half_y = truth * Rotation::from_rotation_y(PI);
        assert!(rotation_error(ObjectClass::SugarBox, truth, half_y) < 1e-3);
        assert!((rotation_error(ObjectClass::PowerDrill, truth, half_y) - PI).abs() < 1e-3);
        let spun = truth * Rotation::from_rotation_z(0.9);
        assert!(rotation_error(ObjectClass::TomatoSoupCan, truth, spun) < 1e-3);
        assert!((rotation_error(ObjectClass::SugarBox, truth, spun) - 0.9).abs() < 1e-3);
        let flipped = truth * Rotation::from_rotation_x(PI);
        assert!(rotation_error(ObjectClass::TunaFishCan, truth, flipped) < 1e-3);
    }

    #[test]
    fn surface_distance_of_a_shift_is_the_shift() {
        let cat = Catalogue::builtin();
        for class in [ObjectClass::PowerDrill, ObjectClass::CrackerBox] {
            let t = ModelTemplate::new(cat.model(class), 600, 3);
            let truth = Pose::from_parts(Vector::new(0.5, 0.0, 0.1), Rotation::from_rotation_z(0.3));
            let shifted = Pose::from_parts(truth.translation + Vector::new(0.0, 0.004, 0.0), truth.rotation);
            assert!((mean_surface_distance(&t, &truth, &shifted) - 0.004).abs() < 1e-4);
            let turned = truth * Rotation::from_rotation_y(PI);
            let d = mean_surface_distance(&t, &truth, &turned);
            if class == ObjectClass::CrackerBox { assert!(d < 1e-4) } else { assert!(d > 0.02) }
        }
    }
}
