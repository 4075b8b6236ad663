//! The Franka Emika Panda: Craig-convention DH parameters, limits, home, and forward kinematics
//! with the suction tool.
//!
//! Frame `i` (1..=7) rotates with joint `i`; frame 8 is the flange and frame 9 the suction tip.
//! Each row of the DH table gives `T_{i-1,i} = RotX(alpha) TransX(a) RotZ(q_i) TransZ(d)`.
//! The tool is rotated pi/4 about the flange z axis and its tip lies 0.134 m along it; the tip's
//! z axis is the approach direction (it points out of the cup, into the surface being grasped).

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};

use math::{Pose, Rotation, Vector};

use crate::rrt::{DOF, JointLimits, Joints};

/// `(a, d, alpha)` for joints 1..=7 and the flange, metres and radians.
pub const DH: [(f32, f32, f32); 8] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -FRAC_PI_2),
    (0.0, 0.316, FRAC_PI_2),
    (0.0825, 0.0, FRAC_PI_2),
    (-0.0825, 0.384, -FRAC_PI_2),
    (0.0, 0.0, FRAC_PI_2),
    (0.088, 0.0, FRAC_PI_2),
    (0.0, 0.107, 0.0),
];

/// Distance from the flange to the suction tip along the flange z axis, m.
pub const TOOL_LENGTH: f32 = 0.134;
/// Rotation of the tool about the flange z axis, rad.
pub const TOOL_YAW: f32 = FRAC_PI_4;

/// Joint position limits and velocity limits of the Panda.
pub const LIMITS: JointLimits = JointLimits {
    min: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    max_velocity: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
};

/// Home configuration: `[0, -pi/4, 0, -pi/2, 0, pi/4, pi/4]`.
pub const HOME: Joints = [0.0, -FRAC_PI_4, 0.0, -FRAC_PI_2, 0.0, FRAC_PI_4, FRAC_PI_4];

/// Number of frames [`frames`] returns: base (0), joints 1..=7, flange (8), tip (9).
pub const FRAME_COUNT: usize = DOF + 3;
/// Index of the flange frame.
pub const FLANGE: usize = DOF + 1;
/// Index of the suction-tip frame.
pub const TIP: usize = DOF + 2;

/// A DH row as one rigid transform: `RotX(alpha) TransX(a) RotZ(q) TransZ(d)` is
/// `(Rx(alpha) Rz(q), (a, -d sin alpha, d cos alpha))`, since `Rx(alpha)` fixes `(a, 0, 0)` and
/// `Rz(q)` fixes `(0, 0, d)`. FK is most of IK's and the collision checks' time: the constant
/// rotation and translation are computed once.
struct DhRow {
    rx: Rotation,
    offset: Vector,
}

fn dh_rows() -> &'static ([DhRow; 8], Pose) {
    static ROWS: std::sync::LazyLock<([DhRow; 8], Pose)> = std::sync::LazyLock::new(|| {
        let rows = DH.map(|(a, d, alpha)| {
            let (s, c) = alpha.sin_cos();
            DhRow { rx: Rotation::from_rotation_x(alpha), offset: Vector::new(a, -d * s, d * c) }
        });
        let tool = Pose::from_parts(Vector::new(0.0, 0.0, TOOL_LENGTH), Rotation::from_rotation_z(TOOL_YAW));
        (rows, tool)
    });
    &ROWS
}

/// Every frame's pose in the world (the base is at the origin).
pub fn frames(q: &Joints) -> [Pose; FRAME_COUNT] {
    let (rows, tool) = dh_rows();
    let mut out = [Pose::IDENTITY; FRAME_COUNT];
    let mut t = Pose::IDENTITY;
    for (i, row) in rows.iter().enumerate() {
        let qi = if i < DOF { q[i] } else { 0.0 };
        t *= Pose::from_parts(row.offset, row.rx * Rotation::from_rotation_z(qi));
        out[i + 1] = t;
    }
    out[TIP] = t * *tool;
    out
}

/// Pose of the suction tip: its origin is the contact point, its z axis the approach direction.
pub fn tip_pose(q: &Joints) -> Pose {
    frames(q)[TIP]
}

/// Whether every joint is within its limits.
pub fn within_limits(q: &Joints) -> bool {
    (0..DOF).all(|i| q[i] >= LIMITS.min[i] && q[i] <= LIMITS.max[i])
}

/// Geometric Jacobian of the tip: rows 0-2 linear velocity, rows 3-5 angular velocity (world
/// frame), one column per joint: `J_i = [z_i x (p_tip - p_i); z_i]` with `z_i`, `p_i` the axis and
/// origin of joint `i`'s frame.
pub fn jacobian(q: &Joints) -> nalgebra::SMatrix<f32, 6, DOF> {
    jacobian_of(&frames(q))
}

/// [`jacobian`] from the frames [`frames`] gave (IK has them already).
pub fn jacobian_of(f: &[Pose; FRAME_COUNT]) -> nalgebra::SMatrix<f32, 6, DOF> {
    let tip = f[TIP].translation;
    let mut j = nalgebra::SMatrix::<f32, 6, DOF>::zeros();
    for i in 0..DOF {
        let frame = f[i + 1];
        let z = frame.rotation * Vector::Z;
        let v = z.cross(tip - frame.translation);
        for k in 0..3 {
            j[(k, i)] = v[k];
            j[(k + 3, i)] = z[k];
        }
    }
    j
}

/// Upper bounds on how far any point of the arm, tool and a held object (up to 0.3 m across)
/// moves per radian of each joint, m. By the triangle inequality a point's distance from joint
/// `i`'s axis is at most the sum of the skeleton's segment lengths beyond joint `i`'s origin
/// (0.316, 0.0825, 0.0825, 0.384, 0.088, 0.107, 0.134, then 0.3 held), plus 0.09 of capsule
/// radius.
pub const LEVER_ARM: Joints = [1.59, 1.59, 1.27, 1.19, 0.72, 0.72, 0.63];

/// Edge-check resolution for RRT-Connect: configurations along an edge are at most
/// `max_displacement` apart in Cartesian space for every point of the robot.
pub fn edge_resolution(max_displacement: f32) -> crate::rrt::EdgeResolution {
    crate::rrt::EdgeResolution { lever_arm: LEVER_ARM, max_displacement }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_matches_an_independent_computation() {
        // Values from multiplying the 4x4 DH matrices of the table by hand (Python, float64):
        // joint 3 origin (-0.223446, 0, 0.556446), flange (0.136083, 0, 0.837647) pointing down,
        // tip 0.134 m below the flange.
        let f = frames(&HOME);
        let close = |p: Vector, e: [f32; 3]| (p - Vector::from(e)).length() < 1e-5;
        assert!(close(f[1].translation, [0.0, 0.0, 0.333]));
        assert!(close(f[3].translation, [-0.223446, 0.0, 0.556446]));
        assert!(close(f[4].translation, [-0.165109, 0.0, 0.614782]));
        assert!(close(f[5].translation, [0.048083, 0.0, 0.944647]));
        assert!(close(f[7].translation, [0.136083, 0.0, 0.944647]));
        assert!(close(f[FLANGE].translation, [0.136083, 0.0, 0.837647]));
        assert!(close(f[TIP].translation, [0.136083, 0.0, 0.703647]));
        assert!((f[TIP].rotation * Vector::Z - Vector::new(0.0, 0.0, -1.0)).length() < 1e-5);
        assert!(within_limits(&HOME));
    }

    #[test]
    fn frames_are_the_products_of_the_dh_rows() {
        // The row as the table writes it, four factors, against the folded transform.
        let row = |a: f32, d: f32, alpha: f32, q: f32| {
            Pose::from_rotation(Rotation::from_rotation_x(alpha))
                * Pose::from_translation(Vector::new(a, 0.0, 0.0))
                * Pose::from_rotation(Rotation::from_rotation_z(q))
                * Pose::from_translation(Vector::new(0.0, 0.0, d))
        };
        // Axis by axis: the angle from a quaternion dot product is coarse in f32 near zero.
        let same = |a: Rotation, b: Rotation| {
            [Vector::X, Vector::Y, Vector::Z].iter().all(|v| (a * *v - b * *v).length() < 1e-5)
        };
        for q in [HOME, [0.3, -0.5, 0.2, -1.8, 0.1, 1.5, 0.4], [-2.5, 1.2, 2.8, -0.3, -2.0, 3.5, -2.8]] {
            let f = frames(&q);
            let mut t = Pose::IDENTITY;
            for (i, &(a, d, alpha)) in DH.iter().enumerate() {
                t *= row(a, d, alpha, if i < DOF { q[i] } else { 0.0 });
                assert!((f[i + 1].translation - t.translation).length() < 1e-5, "frame {}", i + 1);
                assert!(same(f[i + 1].rotation, t.rotation), "frame {}", i + 1);
            }
            let tip = t * row(0.0, TOOL_LENGTH, 0.0, TOOL_YAW);
            assert!((f[TIP].translation - tip.translation).length() < 1e-5);
            assert!(same(f[TIP].rotation, tip.rotation));
        }
    }

    #[test]
    fn lever_arms_bound_the_motion_of_the_tool() {
        // A 1 mrad turn of each joint moves the tip (plus 0.3 m) by less than its lever arm.
        let mut rng_q = 0.37f32;
        for _ in 0..200 {
            let q: Joints = std::array::from_fn(|i| {
                rng_q = (rng_q * 9301.0 + 49297.0) % 233280.0;
                LIMITS.min[i] + (LIMITS.max[i] - LIMITS.min[i]) * rng_q / 233280.0
            });
            let far = |q: &Joints| tip_pose(q).transform_point(Vector::new(0.0, 0.0, 0.3));
            for i in 0..DOF {
                let mut qd = q;
                qd[i] += 1e-3;
                let moved = (far(&qd) - far(&q)).length() / 1e-3;
                assert!(moved < LEVER_ARM[i], "joint {i}: {moved} m/rad");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = [0.3, -0.5, 0.2, -1.8, 0.1, 1.5, 0.4];
        let j = jacobian(&q);
        let h = 1e-3;
        for i in 0..DOF {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let dp = (tip_pose(&qp).translation - tip_pose(&qm).translation) / (2.0 * h);
            for k in 0..3 {
                assert!((dp[k] - j[(k, i)]).abs() < 2e-3, "joint {i} axis {k}: {} vs {}", dp[k], j[(k, i)]);
            }
        }
    }
}
