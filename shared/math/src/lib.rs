//! The one math vocabulary of the project.
//!
//! Every crate uses the pose and vector types that rapier and parry use (glam `Vec3`, `Quat`
//! and glamx `Pose3`), re-exported here so that no crate depends on a second glam by accident.
//! Positions are metres in the world frame: z up, robot base at the origin.
//!
//! ```
//! use math::{Pose, Rotation, Vector, quat_from_xyzw, quat_to_xyzw};
//! let pose = Pose::from_parts(Vector::new(0.5, 0.0, 0.1), Rotation::from_rotation_z(0.5));
//! let q = quat_to_xyzw(pose.rotation);
//! assert!((quat_from_xyzw(q).unwrap().dot(pose.rotation) - 1.0).abs() < 1e-6);
//! ```
#![warn(missing_docs)]

pub use parry3d::math::{Matrix, Pose, Real, Rotation, Vector};

/// Quaternion as `[x, y, z, w]`, the order of the wire formats and the JSON output.
pub fn quat_to_xyzw(q: Rotation) -> [f32; 4] {
    [q.x, q.y, q.z, q.w]
}

/// A pose as `[x, y, z, qx, qy, qz, qw]`, the layout of the data set and the learned models.
pub fn pose_to_array(p: &Pose) -> [f32; 7] {
    let q = quat_to_xyzw(p.rotation);
    [p.translation.x, p.translation.y, p.translation.z, q[0], q[1], q[2], q[3]]
}

/// Unit quaternion from `[x, y, z, w]`; `None` when the input is not finite or has zero norm.
pub fn quat_from_xyzw(q: [f32; 4]) -> Option<Rotation> {
    let r = Rotation::from_xyzw(q[0], q[1], q[2], q[3]);
    let n = r.length();
    (n.is_finite() && n > 1e-6).then(|| r / n)
}

/// Angle in radians between two rotations, in [0, pi].
pub fn rotation_angle_between(a: Rotation, b: Rotation) -> f32 {
    let d = a.dot(b).abs().min(1.0);
    2.0 * d.acos()
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f32::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyzw_round_trip_normalises() {
        let q = quat_from_xyzw([0.0, 0.0, 2.0, 0.0]).unwrap();
        assert!((q.length() - 1.0).abs() < 1e-6);
        assert!(quat_from_xyzw([0.0; 4]).is_none());
        assert!(quat_from_xyzw([f32::NAN, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn angle_between_is_double_cover_aware() {
        let a = Rotation::from_rotation_z(0.3);
        assert!(rotation_angle_between(a, -a) < 1e-3);
        let b = Rotation::from_rotation_z(0.8);
        assert!((rotation_angle_between(a, b) - 0.5).abs() < 1e-4);
    }

    #[test]
    fn wrap_angle_range() {
        for (a, w) in [(0.0, 0.0), (4.0, 4.0 - std::f32::consts::TAU), (-4.0, -4.0 + std::f32::consts::TAU)] {
            assert!((wrap_angle(a) - w).abs() < 1e-5);
        }
    }
}
