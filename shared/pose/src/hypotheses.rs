//! Orientation hypotheses: every object axis turned toward the dominant observed surface normal
//! (and toward world up, for a face seen obliquely), swept through yaw steps about it; and
//! every object axis along the observed points' long axis, swept through roll steps about it.
//!
//! Piles leave objects lying on a face, often tilted against a neighbour; the largest visible
//! face then carries most of the target's pixels, so its normal is where one of the object's
//! axes points. A round object lying on its side has no such face but a long axis, about which
//! it may lie at any roll. The sweeps are coarse: refinement turns the nearest step into place.

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use math::{Rotation, Vector};

/// Normals within this cosine (about 15 deg) vote for one another.
const CLUSTER_COS: f32 = 0.966;
/// Normals examined for the dominant direction.
const NORMAL_SAMPLES: usize = 256;
/// A spread this many times the next counts as a long axis.
const ELONGATED: f64 = 1.5;

/// The most common surface normal among `normals` (zero vectors skipped): the mean of the
/// largest 15-degree cluster; `None` when no normal is known.
pub(crate) fn dominant_normal(normals: &[Vector]) -> Option<Vector> {
    let known: Vec<Vector> = normals.iter().copied().filter(|n| *n != Vector::ZERO).collect();
    let stride = known.len().div_ceil(NORMAL_SAMPLES).max(1);
    let sample: Vec<Vector> = known.iter().copied().step_by(stride).collect();
    let votes = |n: Vector| sample.iter().filter(|m| m.dot(n) > CLUSTER_COS).count();
    let best = sample.iter().copied().max_by_key(|&n| votes(n))?;
    let mean: Vector = sample.iter().copied().filter(|m| m.dot(best) > CLUSTER_COS).sum();
    Some(mean.normalize_or(best))
}

/// For each direction in `ups`, each of the six signed object axes turned onto it and then
/// rotated about it in `yaw_steps` equal steps.
///
/// Built as `tilt(up) * Rz(yaw) * C` with `C` an axis-aligned rotation taking the object axis to
/// world z, so that with a multiple of 4 steps the set is closed under the axis-aligned
/// symmetries of a shape (duplicates can then be dropped exactly).
pub(crate) fn orientations(ups: &[Vector], yaw_steps: usize) -> Vec<Rotation> {
    let to_z = [
        Rotation::from_rotation_y(-FRAC_PI_2), // +x up
        Rotation::from_rotation_y(FRAC_PI_2),  // -x up
        Rotation::from_rotation_x(FRAC_PI_2),  // +y up
        Rotation::from_rotation_x(-FRAC_PI_2), // -y up
        Rotation::IDENTITY,                    // +z up
        Rotation::from_rotation_x(PI),         // -z up
    ];
    let steps = yaw_steps.max(1);
    let mut out = Vec::with_capacity(ups.len() * to_z.len() * steps);
    for &up in ups {
        let tilt = Rotation::from_rotation_arc(Vector::Z, up);
        for c in to_z {
            for s in 0..steps {
                out.push((tilt * Rotation::from_rotation_z(TAU * s as f32 / steps as f32) * c).normalize());
            }
        }
    }
    out
}

/// The direction of largest spread of `points` about `centroid` when it clearly dominates
/// (variance at least `1.5` times the next): the long axis of an object lying on its side.
pub(crate) fn principal_axis(points: &[Vector], centroid: Vector) -> Option<Vector> {
    let stride = points.len().div_ceil(1000).max(1);
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points.iter().step_by(stride) {
        let d = nalgebra::Vector3::new(
            (p.x - centroid.x) as f64,
            (p.y - centroid.y) as f64,
            (p.z - centroid.z) as f64,
        );
        cov += d * d.transpose();
    }
    let eigen = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let (first, second) = (eigen.eigenvalues[order[0]], eigen.eigenvalues[order[1]]);
    let v = eigen.eigenvectors.column(order[0]);
    (first >= ELONGATED * second && first > 0.0)
        .then(|| Vector::new(v[0] as f32, v[1] as f32, v[2] as f32).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dominant_normal_is_the_largest_cluster() {
        let up = Vector::new(0.1, 0.0, 1.0).normalize();
        let side = Vector::X;
        let mut normals = vec![up; 60];
        normals.extend(vec![side; 40]);
        normals.extend(vec![Vector::ZERO; 10]);
        assert!((dominant_normal(&normals).unwrap() - up).length() < 1e-5);
        assert!(dominant_normal(&[Vector::ZERO]).is_none());
    }

    #[test]
    fn principal_axis_of_a_line_of_points() {
        let dir = Vector::new(1.0, 2.0, 0.5).normalize();
        let side = dir.cross(Vector::Z).normalize();
        let points: Vec<Vector> =
            (0..100).map(|i| dir * (i as f32 * 0.01) + side * (0.002 * (i % 3) as f32)).collect();
        let c = points.iter().copied().sum::<Vector>() / 100.0;
        assert!(principal_axis(&points, c).unwrap().dot(dir).abs() > 0.999);
        // A square patch has no long axis.
        let square: Vec<Vector> =
            (0..100).map(|i| Vector::new((i % 10) as f32, (i / 10) as f32, 0.0)).collect();
        assert!(principal_axis(&square, Vector::new(4.5, 4.5, 0.0)).is_none());
    }

    #[test]
    fn orientations_put_each_axis_up() {
        let up = Vector::new(0.2, -0.1, 1.0).normalize();
        let rots = orientations(&[up], 4);
        assert_eq!(rots.len(), 24);
        for (i, r) in rots.iter().enumerate() {
            let axis = [Vector::X, -Vector::X, Vector::Y, -Vector::Y, Vector::Z, -Vector::Z][i / 4];
            assert!((*r * axis - up).length() < 1e-5);
        }
        // Closed under the axis-aligned rotations: every r * s is in the set.
        for r in &rots {
            for s in crate::template::axis_rotations() {
                assert!(rots.iter().any(|q| q.dot(*r * s).abs() > 1.0 - 1e-6));
            }
        }
    }
}
