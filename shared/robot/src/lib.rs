//! The robot: a Franka Panda with a suction gripper.
//!
//! - [`panda`]: DH kinematics, limits, home, the tip pose and Jacobian.
//! - [`IkSolver`]: damped-least-squares IK for suction grasps (point + approach axis, free
//!   rotation about it) with seeded restarts.
//! - [`RobotChecker`]: capsule collision model of arm and tool (plus a held object) against a
//!   [`CollisionWorld`] and itself.
//! - [`rrt_connect`]: seeded RRT-Connect in joint space with edge checks at a Cartesian
//!   resolution, shortcutting, and [`Trajectory`] time parameterisation.
//!
//! ```
//! use robot::{IkSolver, SuctionTarget, panda};
//! use math::Vector;
//! use rand_chacha::{ChaCha8Rng, rand_core::SeedableRng};
//! let target = SuctionTarget { point: Vector::new(0.5, 0.0, 0.2), approach: -Vector::Z };
//! let q = IkSolver::default().solve(&target, &panda::HOME, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
//! assert!((panda::tip_pose(&q).translation - target.point).length() < 1e-3);
//! ```
#![warn(missing_docs)]
// Joint-indexed loops read like the kinematics equations (as in rapier).
#![allow(clippy::needless_range_loop)]

pub mod collision;
pub mod ik;
pub mod panda;
pub mod rrt;

pub use collision::{Attached, CheckerIn, CollisionWorld, Contact, HELD_CONTACT_TOLERANCE, RobotChecker};
pub use ik::{IkError, IkSolver, SuctionTarget};
pub use rrt::{
    DOF, EdgeResolution, JointLimits, JointPath, Joints, RrtError, RrtParams, Trajectory, Validity,
    rrt_connect,
};
