//! Inverse kinematics for suction grasps: put the tip on a point with its approach axis along a
//! direction; the rotation about that axis is free (a 5-DoF constraint).
//!
//! Damped least squares, `dq = J^T (J J^T + lambda^2 I)^-1 e`, with the error
//! `e = [p* - p; z x z*]`: the position error and the axis error, whose cross product has no
//! component about the approach axis, so the free rotation is never driven. Steps are clamped to
//! [`MAX_STEP`] and to the joint limits. The first attempt starts from the caller's seed
//! configuration, restarts from uniformly random ones drawn from the caller's generator.

use math::{Pose, Rotation, Vector};
use nalgebra::{SMatrix, SVector};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::panda::{LIMITS, TIP, frames, jacobian_of};
use crate::rrt::{DOF, Joints};

/// Largest joint change per iteration, rad.
pub const MAX_STEP: f32 = 0.3;
/// Distance from the shoulder (joint 2) beyond which no tip position is reachable, m.
pub const REACH: f32 = 1.0;
const SHOULDER: Vector = Vector::new(0.0, 0.0, 0.333);

/// Where the suction tip must be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SuctionTarget {
    /// Contact point, world frame.
    pub point: Vector,
    /// Approach direction (the tip's z axis): into the surface, i.e. minus the surface normal.
    pub approach: Vector,
}

/// Why IK found no configuration.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum IkError {
    /// The target has a non-finite point or a zero approach vector.
    #[error("IK target is not a finite point with a non-zero approach direction")]
    InvalidTarget,
    /// The point is farther from the shoulder than the arm reaches.
    #[error("target {distance:.3} m from the shoulder is beyond the arm's reach ({REACH} m)")]
    OutOfReach {
        /// Distance from the shoulder, m.
        distance: f32,
    },
    /// No attempt converged within the joint limits.
    #[error("no IK solution within the joint limits after {attempts} attempts")]
    NoSolution {
        /// Attempts made (seed plus restarts).
        attempts: usize,
    },
    /// Attempts converged, but the caller's test (e.g. a collision check) rejected every solution.
    #[error("all {solutions} IK solutions found in {attempts} attempts were rejected")]
    Rejected {
        /// Converged solutions, all rejected.
        solutions: usize,
        /// Attempts made (seed plus restarts).
        attempts: usize,
    },
}

/// Damped-least-squares IK with restarts.
#[derive(Clone, Copy, Debug)]
#[must_use]
pub struct IkSolver {
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Random restarts after the seeded attempt.
    pub restarts: usize,
    /// Position tolerance, m.
    pub position_tolerance: f32,
    /// Approach-axis tolerance, rad.
    pub angle_tolerance: f32,
    /// Damping `lambda`.
    pub damping: f32,
}

impl Default for IkSolver {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            restarts: 16,
            position_tolerance: 5e-4,
            angle_tolerance: 0.5f32.to_radians(),
            damping: 0.05,
        }
    }
}

impl IkSolver {
    /// Sets the number of random restarts.
    pub fn restarts(mut self, n: usize) -> Self {
        self.restarts = n;
        self
    }

    /// Sets the iterations per attempt.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// A configuration that puts the tip on `target`, trying `seed` first.
    pub fn solve(
        &self,
        target: &SuctionTarget,
        seed: &Joints,
        rng: &mut ChaCha8Rng,
    ) -> Result<Joints, IkError> {
        let approach = target.approach.normalize_or_zero();
        if !target.point.is_finite() || approach == Vector::ZERO {
            return Err(IkError::InvalidTarget);
        }
        let distance = (target.point - SHOULDER).length();
        if distance > REACH {
            return Err(IkError::OutOfReach { distance });
        }
        let target = SuctionTarget { point: target.point, approach };
        self.restarted(&target, None, Some(seed), rng, |_| true)
    }

    /// A configuration that puts the tip frame exactly at `tip` (position and full rotation):
    /// for moving a held object to a given pose, where the rotation about the approach is no
    /// longer free.
    pub fn solve_pose(&self, tip: &Pose, seed: &Joints, rng: &mut ChaCha8Rng) -> Result<Joints, IkError> {
        self.solve_pose_where(tip, seed, rng, |_| true)
    }

    /// [`IkSolver::solve_pose`], going on through the restarts until a solution passes `accept`:
    /// the arm is redundant, so a solution that collides often has a neighbour (another elbow,
    /// another wrist) that does not.
    pub fn solve_pose_where(
        &self,
        tip: &Pose,
        seed: &Joints,
        rng: &mut ChaCha8Rng,
        accept: impl FnMut(&Joints) -> bool,
    ) -> Result<Joints, IkError> {
        self.pose_restarted(tip, Some(seed), rng, accept)
    }

    /// [`IkSolver::solve_pose_where`] from the random restarts alone: for a search that already
    /// made the seeded attempt (it is deterministic, so it would give the same answer again).
    /// The restarts draw what they would have drawn after the seeded attempt.
    pub fn solve_pose_restarts_where(
        &self,
        tip: &Pose,
        rng: &mut ChaCha8Rng,
        accept: impl FnMut(&Joints) -> bool,
    ) -> Result<Joints, IkError> {
        self.pose_restarted(tip, None, rng, accept)
    }

    fn pose_restarted(
        &self,
        tip: &Pose,
        seed: Option<&Joints>,
        rng: &mut ChaCha8Rng,
        accept: impl FnMut(&Joints) -> bool,
    ) -> Result<Joints, IkError> {
        if !tip.is_finite() {
            return Err(IkError::InvalidTarget);
        }
        let distance = (tip.translation - SHOULDER).length();
        if distance > REACH {
            return Err(IkError::OutOfReach { distance });
        }
        let target = SuctionTarget { point: tip.translation, approach: tip.rotation * Vector::Z };
        self.restarted(&target, Some(tip.rotation), seed, rng, accept)
    }

    /// The seeded attempt (when there is a seed), then the random restarts.
    fn restarted(
        &self,
        target: &SuctionTarget,
        rotation: Option<Rotation>,
        seed: Option<&Joints>,
        rng: &mut ChaCha8Rng,
        mut accept: impl FnMut(&Joints) -> bool,
    ) -> Result<Joints, IkError> {
        let attempts = self.restarts + usize::from(seed.is_some());
        let mut rejected = 0;
        for attempt in 0..attempts {
            let start = match seed {
                Some(seed) if attempt == 0 => *seed,
                _ => std::array::from_fn(|i| rng.random_range(LIMITS.min[i]..LIMITS.max[i])),
            };
            if let Some(q) = self.solve_from(target, rotation, start) {
                if accept(&q) {
                    return Ok(q);
                }
                rejected += 1;
            }
        }
        Err(if rejected > 0 {
            IkError::Rejected { solutions: rejected, attempts }
        } else {
            IkError::NoSolution { attempts }
        })
    }

    /// One damped-least-squares descent from `q`; with `rotation`, the whole tip rotation is
    /// matched (error `sum_i x_i x x*_i / 2` over the frame axes), else only the approach axis.
    fn solve_from(
        &self,
        target: &SuctionTarget,
        rotation: Option<Rotation>,
        mut q: Joints,
    ) -> Option<Joints> {
        clamp_to_limits(&mut q);
        for _ in 0..self.max_iterations {
            let f = frames(&q);
            let tip = f[TIP];
            let z = tip.rotation * Vector::Z;
            let ep = target.point - tip.translation;
            let (ew, angle) = match rotation {
                None => (z.cross(target.approach), z.dot(target.approach).clamp(-1.0, 1.0).acos()),
                Some(r) => {
                    let ew = [Vector::X, Vector::Y, Vector::Z]
                        .iter()
                        .map(|a| (tip.rotation * *a).cross(r * *a))
                        .sum::<Vector>()
                        * 0.5;
                    (ew, math::rotation_angle_between(tip.rotation, r))
                }
            };
            if ep.length() < self.position_tolerance && angle < self.angle_tolerance {
                return Some(q);
            }
            // Past 90 degrees the cross product shrinks again; push along any perpendicular.
            let ew = if angle > std::f32::consts::FRAC_PI_2 && ew.length() < 0.5 {
                z.any_orthonormal_vector()
            } else {
                ew
            };
            let e = SVector::<f32, 6>::from_column_slice(&[ep.x, ep.y, ep.z, ew.x, ew.y, ew.z]);
            let j = jacobian_of(&f);
            let jjt = j * j.transpose() + SMatrix::<f32, 6, 6>::identity() * (self.damping * self.damping);
            let dq = j.transpose() * jjt.cholesky()?.solve(&e);
            let scale = (MAX_STEP / dq.amax()).min(1.0);
            for i in 0..DOF {
                q[i] += dq[i] * scale;
            }
            clamp_to_limits(&mut q);
        }
        None
    }
}

fn clamp_to_limits(q: &mut Joints) {
    for i in 0..DOF {
        q[i] = q[i].clamp(LIMITS.min[i], LIMITS.max[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::{HOME, tip_pose, within_limits};
    use rand_chacha::rand_core::SeedableRng;

    #[test]
    fn ik_fk_round_trip_over_random_reachable_poses() {
        // Property: for targets made by FK of random configurations, IK from the home pose finds
        // a configuration whose tip is within 1 mm and 1 degree of the target.
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let solver = IkSolver::default();
        let mut solved = 0;
        for _ in 0..200 {
            let q: Joints = std::array::from_fn(|i| rng.random_range(LIMITS.min[i]..LIMITS.max[i]));
            let tip = tip_pose(&q);
            let target = SuctionTarget { point: tip.translation, approach: tip.rotation * Vector::Z };
            let Ok(sol) = solver.solve(&target, &HOME, &mut rng) else { continue };
            solved += 1;
            assert!(within_limits(&sol));
            let got = tip_pose(&sol);
            assert!((got.translation - target.point).length() < 1e-3);
            assert!((got.rotation * Vector::Z).dot(target.approach) > 1f32.to_radians().cos());
        }
        assert!(solved >= 190, "solved {solved} of 200");
    }

    #[test]
    fn full_pose_ik_matches_position_and_rotation() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let solver = IkSolver::default();
        let mut solved = 0;
        for _ in 0..100 {
            let q: Joints = std::array::from_fn(|i| rng.random_range(LIMITS.min[i]..LIMITS.max[i]));
            let tip = tip_pose(&q);
            let Ok(sol) = solver.solve_pose(&tip, &HOME, &mut rng) else { continue };
            solved += 1;
            let got = tip_pose(&sol);
            assert!((got.translation - tip.translation).length() < 1e-3);
            assert!(math::rotation_angle_between(got.rotation, tip.rotation) < 1f32.to_radians());
        }
        assert!(solved >= 90, "solved {solved} of 100");
    }

    #[test]
    fn a_rejected_solution_gives_way_to_another_from_the_restarts() {
        // The redundant arm reaches one tip frame with either sign of joint 1 (the elbow on
        // either side); a test that rejects the seeded side gets the other one.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let solver = IkSolver::default();
        let tip = tip_pose(&HOME);
        let seeded = solver.solve_pose(&tip, &HOME, &mut rng).expect("home is reachable");
        let side = seeded[0].signum();
        let other = solver
            .solve_pose_where(&tip, &HOME, &mut rng, |q| q[0].signum() != side && q[0].abs() > 0.2)
            .expect("the other side reaches it too");
        assert!(other[0].signum() != side);
        assert!((tip_pose(&other).translation - tip.translation).length() < 1e-3);
        // A test nothing passes: the error says solutions were found and all refused.
        let refused = solver.restarts(3).solve_pose_where(&tip, &HOME, &mut rng, |_| false);
        assert!(matches!(refused, Err(IkError::Rejected { attempts: 4, solutions: 1.. })), "{refused:?}");
    }

    #[test]
    fn the_restarts_alone_find_what_follows_a_refused_seeded_attempt() {
        let solver = IkSolver::default();
        let tip = tip_pose(&HOME);
        let seeded = solver.solve_pose(&tip, &HOME, &mut ChaCha8Rng::seed_from_u64(0)).expect("reachable");
        let other_side = |q: &Joints| q[0].signum() != seeded[0].signum() && q[0].abs() > 0.2;
        let after_seed = solver.solve_pose_where(&tip, &HOME, &mut ChaCha8Rng::seed_from_u64(9), other_side);
        let restarts = solver.solve_pose_restarts_where(&tip, &mut ChaCha8Rng::seed_from_u64(9), other_side);
        assert_eq!(after_seed.expect("the other side"), restarts.expect("the other side"));
        let refused =
            solver.restarts(3).solve_pose_restarts_where(&tip, &mut ChaCha8Rng::seed_from_u64(9), |_| false);
        assert!(matches!(refused, Err(IkError::Rejected { attempts: 3, .. })), "{refused:?}");
    }

    #[test]
    fn unreachable_and_invalid_targets_say_why() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let solver = IkSolver::default();
        let far = SuctionTarget { point: Vector::new(1.5, 0.0, 0.3), approach: -Vector::Z };
        assert!(matches!(solver.solve(&far, &HOME, &mut rng), Err(IkError::OutOfReach { .. })));
        let bad = SuctionTarget { point: Vector::new(0.5, 0.0, 0.3), approach: Vector::ZERO };
        assert_eq!(solver.solve(&bad, &HOME, &mut rng), Err(IkError::InvalidTarget));
        // Inside the reach sphere but under the robot's own base, facing up into it.
        let under = SuctionTarget { point: Vector::new(0.0, 0.0, 0.02), approach: Vector::Z };
        assert!(matches!(
            solver.restarts(2).solve(&under, &HOME, &mut rng),
            Err(IkError::NoSolution { attempts: 3 })
        ));
    }
}
