//! Motion planning for the episode's steps: pick, put down on the table, insert into the shelf.
//!
//! Every step is a sequence of [`Segment`]s: free motions planned by RRT-Connect with 2.5 mm
//! clearance at a 5 mm edge resolution (so the continuous motion is collision-free), and
//! straight tool lines of 2 cm steps, each solved by IK seeded with the previous configuration.
//! Lines touch things on purpose (the cup meets the grasped surface, a held object leaves or
//! reaches a resting contact), so they are checked without clearance and with 1 cm of allowed
//! penetration for the held object, the margins ReorientBot allows at contact.
//!
//! Facts used (reference, section 6): pre-grasp 0.1 m back along the approach, approach in
//! 0.02 m steps, lift 0.2 m; the reorientation pose is reached from 0.1 m above; the pre-place
//! pose is 0.3 m toward the robot (-y) and the insertion is 5 Cartesian steps.

use std::time::Instant;

use math::{Pose, Vector};
use rand_chacha::ChaCha8Rng;
use robot::rrt::edge_is_valid;
use robot::{
    Attached, CollisionWorld, EdgeResolution, HELD_CONTACT_TOLERANCE, IkSolver, Joints, RobotChecker,
    RrtParams, SuctionTarget, panda,
};
use serde::Serialize;
use world::ObjectModel;

use crate::failure::Failure;
use crate::scene_world::{attached, fixed_part};

/// Pre-grasp distance back along the approach, m.
pub const PRE_GRASP: f32 = 0.10;
/// Lift after grasping, m.
pub const LIFT: f32 = 0.20;
/// Height above the reorientation pose the held object comes down from, m.
pub const ABOVE_RELEASE: f32 = 0.10;
/// After a release the cup first backs off this far along its own axis, m, then retreats.
pub const RELEASE_BACK_OFF: f32 = 0.02;
// The shelf's approach lane: placements are chosen where the arm can use it.
pub use world::shelf::{INSERT_CLEARANCE, PRE_PLACE};
/// Cartesian step of a tool line, m.
pub const LINE_STEP: f32 = 0.02;
/// Largest joint change between consecutive line configurations; more means IK flipped branch.
const MAX_LINE_JUMP: f32 = 0.35;
/// Random restarts when a configuration must also be collision-free: the first solution IK finds
/// often puts the elbow or wrist into the table or the pile while another reaches the same tip
/// frame clear of them.
const CLEAR_IK_RESTARTS: usize = 4;
/// Two IK solutions of one tip frame count as different arm postures when some joint differs by
/// more than this, rad.
const DISTINCT_SOLUTION: f32 = 0.1;

/// One piece of a plan.
#[derive(Clone, Debug, PartialEq)]
pub enum Segment {
    /// Move through these configurations (the first is where the arm already is).
    Path(Vec<Joints>),
    /// Switch the suction on: the target is held from here.
    Attach,
    /// Switch the suction off.
    Release,
}

/// A planned step: segments in order, and the configuration at the end.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// What to execute.
    pub segments: Vec<Segment>,
    /// Configuration after the last segment.
    pub end: Joints,
    /// The segments that are free motions not yet shortcut ([`Motion::defer_shortcuts`]).
    pub rough: Vec<usize>,
}

impl Plan {
    /// The configuration at the release: the end of the path before the first
    /// [`Segment::Release`] (none if the plan releases nothing).
    pub fn release_config(&self) -> Option<Joints> {
        let at = self.segments.iter().position(|s| *s == Segment::Release)?;
        self.segments[..at].iter().rev().find_map(|s| match s {
            Segment::Path(path) => path.last().copied(),
            _ => None,
        })
    }
}

/// Where a search for an accepted IK solution starts.
#[derive(Clone, Copy, Debug)]
pub enum IkStart<'a> {
    /// From this posture, then the random restarts.
    Seed(&'a Joints),
    /// The random restarts alone: the caller's IK already made the seeded attempt, which is
    /// deterministic and would give the same (refused) answer again.
    Restarts,
}

/// Which collision check a configuration must pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    /// A free motion's: every obstacle kept 2.5 mm away ([`Motion::free_ok`]).
    Free,
    /// Where contact is expected: no clearance, the held object may rest on or slightly in its
    /// support ([`Motion::contact_ok`]).
    Contact,
}

/// Planning time spent, by kind, milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlanningTimes {
    /// In IK.
    pub ik_ms: f64,
    /// In RRT-Connect.
    pub rrt_ms: f64,
    /// IK calls.
    pub ik_calls: usize,
    /// RRT-Connect calls.
    pub rrt_calls: usize,
    /// In the foresight: the drops simulated to see where a released object comes to rest
    /// ([`crate::execute::predicted_rest`]).
    pub foresight_ms: f64,
    /// Drops simulated.
    pub foresight_drops: usize,
}

/// Plans the episode's motions; keeps the time it spends.
pub struct Motion {
    ik: IkSolver,
    clear_ik: IkSolver,
    free_checker: RobotChecker,
    contact_checker: RobotChecker,
    resolution: EdgeResolution,
    rrt: RrtParams,
    /// Whether free motions are left unshortcut until [`Motion::shortcut`].
    deferred: bool,
    /// Time spent so far.
    pub times: PlanningTimes,
}

impl Default for Motion {
    fn default() -> Self {
        Self::new()
    }
}

impl Motion {
    /// The planner with the margins above.
    pub fn new() -> Self {
        Self {
            ik: IkSolver::default().restarts(4),
            clear_ik: IkSolver::default().restarts(CLEAR_IK_RESTARTS),
            free_checker: RobotChecker::new().with_margin(0.0025),
            contact_checker: RobotChecker::new().with_held_tolerance(HELD_CONTACT_TOLERANCE),
            resolution: panda::edge_resolution(0.005),
            rrt: RrtParams::default().max_iterations(3000),
            deferred: false,
            times: PlanningTimes::default(),
        }
    }

    /// With `on`, free motions come as RRT-Connect found them, marked in [`Plan::rough`], and
    /// [`Motion::shortcut`] smooths a plan once it is chosen: a search that plans many steps
    /// and drops most spends nothing on smoothing those (shortcutting was four fifths of
    /// RRT-Connect's time). The paths kept are shortcut as before, with other random draws.
    pub fn defer_shortcuts(&mut self, on: bool) {
        self.deferred = on;
    }

    /// Shortcuts `plan`'s rough free motions in `world` holding `held` (what they were planned
    /// in); nothing when it has none.
    pub fn shortcut(
        &mut self,
        plan: &mut Plan,
        world: &CollisionWorld,
        held: Option<&Attached>,
        rng: &mut ChaCha8Rng,
    ) {
        let t = Instant::now();
        for i in std::mem::take(&mut plan.rough) {
            if let Some(Segment::Path(path)) = plan.segments.get_mut(i) {
                let valid = self.free_checker.in_world(world, held);
                robot::rrt::shortcut_path(path, valid, &self.resolution, self.rrt.shortcut_attempts, rng);
            }
        }
        self.times.rrt_ms += t.elapsed().as_secs_f64() * 1e3;
    }

    /// [`Plan::rough`] of a plan whose segment 0 is its free motion.
    fn rough_first(&self) -> Vec<usize> {
        if self.deferred { vec![0] } else { Vec::new() }
    }

    /// IK for the tip at `point` approaching along `approach` (rotation about it free).
    pub fn ik(
        &mut self,
        point: Vector,
        approach: Vector,
        seed: &Joints,
        rng: &mut ChaCha8Rng,
    ) -> Result<Joints, Failure> {
        let t = Instant::now();
        let r = self.ik.solve(&SuctionTarget { point, approach }, seed, rng).map_err(|_| Failure::NoIk);
        self.times.ik_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.ik_calls += 1;
        r
    }

    /// IK for the whole tip frame.
    pub fn ik_pose(&mut self, tip: &Pose, seed: &Joints, rng: &mut ChaCha8Rng) -> Result<Joints, Failure> {
        let t = Instant::now();
        let r = self.ik.solve_pose(tip, seed, rng).map_err(|_| Failure::NoIk);
        self.times.ik_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.ik_calls += 1;
        r
    }

    /// IK for the whole tip frame whose configuration passes `check` holding `held`, and, with
    /// `avoid`, is another arm posture than that one: [`Failure::Collision`] when every solution
    /// found is refused, or straight away when the tool or `held` at `tip` fail the check
    /// ([`Motion::tool_clear`]).
    #[allow(clippy::too_many_arguments)]
    pub fn ik_pose_clear(
        &mut self,
        tip: &Pose,
        start: IkStart<'_>,
        world: &CollisionWorld,
        held: Option<&Attached>,
        check: Check,
        avoid: Option<&Joints>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Joints, Failure> {
        if !self.tool_clear(tip, world, held, check) {
            return Err(Failure::Collision);
        }
        let checker = self.checker(check);
        let t = Instant::now();
        let distinct = |q: &Joints| {
            avoid.is_none_or(|a| (0..robot::DOF).any(|i| (q[i] - a[i]).abs() > DISTINCT_SOLUTION))
        };
        let accept = |q: &Joints| distinct(q) && checker.check(q, world, held).is_ok();
        let r = match start {
            IkStart::Seed(seed) => self.clear_ik.solve_pose_where(tip, seed, rng, accept),
            IkStart::Restarts => self.clear_ik.solve_pose_restarts_where(tip, rng, accept),
        };
        let r = r.map_err(|e| match e {
            robot::IkError::Rejected { .. } => Failure::Collision,
            _ => Failure::NoIk,
        });
        self.times.ik_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.ik_calls += 1;
        r
    }

    /// Whether the tool and `held` at the tip frame `tip` pass `check` (whatever the arm's
    /// posture): a hold whose cup or object is in the way needs no IK to be refused.
    pub fn tool_clear(
        &self,
        tip: &Pose,
        world: &CollisionWorld,
        held: Option<&Attached>,
        check: Check,
    ) -> bool {
        self.checker(check).tool_clear(tip, world, held)
    }

    fn checker(&self, check: Check) -> &RobotChecker {
        match check {
            Check::Free => &self.free_checker,
            Check::Contact => &self.contact_checker,
        }
    }

    /// Whether `q` is collision-free for a free motion (with clearance).
    pub fn free_ok(&self, q: &Joints, world: &CollisionWorld, held: Option<&Attached>) -> bool {
        self.free_checker.check(q, world, held).is_ok()
    }

    /// Whether `q` is collision-free where contact is expected (no clearance; the held object
    /// may rest on or slightly in its support).
    pub fn contact_ok(&self, q: &Joints, world: &CollisionWorld, held: Option<&Attached>) -> bool {
        self.contact_checker.check(q, world, held).is_ok()
    }

    /// A free motion from `from` to `to` by RRT-Connect.
    pub fn free(
        &mut self,
        from: &Joints,
        to: &Joints,
        world: &CollisionWorld,
        held: Option<&Attached>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Joints>, Failure> {
        let t = Instant::now();
        let valid = self.free_checker.in_world(world, held);
        let params = if self.deferred { self.rrt.shortcut_attempts(0) } else { self.rrt };
        let r = robot::rrt_connect(from, to, valid, &panda::LIMITS, &self.resolution, &params, rng);
        self.times.rrt_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.rrt_calls += 1;
        match r {
            Ok(path) => Ok(path.waypoints),
            Err(robot::RrtError::NoPath { .. }) => Err(Failure::NoPath),
            Err(_) => Err(Failure::Collision),
        }
    }

    /// A straight tool line from `q_start` (tip frame `from`) to the same rotation at `to`.
    pub fn line(
        &mut self,
        q_start: &Joints,
        from: &Pose,
        to: Vector,
        world: &CollisionWorld,
        held: Option<&Attached>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Joints>, Failure> {
        self.line_among(q_start, from, to, world, held.map(|h| (h, world)), rng)
    }

    /// [`Motion::line`] with the arm checked against `world` and the held object against its
    /// own obstacles.
    fn line_among(
        &mut self,
        q_start: &Joints,
        from: &Pose,
        to: Vector,
        world: &CollisionWorld,
        held: Option<(&Attached, &CollisionWorld)>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Joints>, Failure> {
        let steps = ((to - from.translation).length() / LINE_STEP).ceil().max(1.0) as usize;
        let mut path = vec![*q_start];
        let mut q = *q_start;
        for k in 1..=steps {
            let p = from.translation.lerp(to, k as f32 / steps as f32);
            let next = self.ik_pose(&Pose::from_parts(p, from.rotation), &q, rng)?;
            let jump = (0..robot::DOF).map(|i| (next[i] - q[i]).abs()).fold(0.0, f32::max);
            if jump > MAX_LINE_JUMP {
                return Err(Failure::NoIk);
            }
            let checker = &self.contact_checker;
            let mut valid = |c: &Joints| {
                checker.check(c, world, None).is_ok()
                    && held.is_none_or(|(h, around)| checker.check_held(c, around, h).is_ok())
            };
            if !edge_is_valid(&q, &next, &mut valid, &self.resolution) {
                return Err(Failure::Collision);
            }
            path.push(next);
            q = next;
        }
        Ok(path)
    }

    /// The rest of a step from a collision-free configuration at `pre` (a free motion ends
    /// there): first the IK solution seeded from `q_now`, the posture the arm is in; when that
    /// collides, or `rest` fails from it, another solution of the same frame. The redundant arm
    /// reaches a frame in several ways, and the first may put the elbow where the straight
    /// line that follows cannot go.
    fn via_pre<T>(
        &mut self,
        pre: &Pose,
        q_now: &Joints,
        world: &CollisionWorld,
        held: Option<&Attached>,
        rng: &mut ChaCha8Rng,
        mut rest: impl FnMut(&mut Self, &Joints, &mut ChaCha8Rng) -> Result<T, Failure>,
    ) -> Result<T, Failure> {
        let first = self.ik_pose(pre, q_now, rng)?;
        let r =
            if self.free_ok(&first, world, held) { rest(self, &first, rng) } else { Err(Failure::Collision) };
        if r.is_ok() {
            return r;
        }
        // `first` is what the seeded attempt gives (or it gave nothing): only the restarts can
        // find another posture.
        match self.ik_pose_clear(pre, IkStart::Restarts, world, held, Check::Free, Some(&first), rng) {
            Ok(other) => rest(self, &other, rng),
            Err(_) => r,
        }
    }

    /// Pick with the tip frame at `tip`: free motion to the pre-grasp 0.1 m back along the
    /// approach, approach, suction on, lift 0.2 m. `world` holds every obstacle,
    /// `without_target` the same minus the object being picked (at `object_pose`). Returns the
    /// plan and the held object.
    #[allow(clippy::too_many_arguments)]
    pub fn plan_pick(
        &mut self,
        q_now: &Joints,
        tip: &Pose,
        model: &ObjectModel,
        object_pose: &Pose,
        world: &CollisionWorld,
        without_target: &CollisionWorld,
        rng: &mut ChaCha8Rng,
    ) -> Result<(Plan, Attached), Failure> {
        let approach = tip.rotation * Vector::Z;
        let pre = Pose::from_parts(tip.translation - approach * PRE_GRASP, tip.rotation);
        let held = attached(model, object_pose, tip);
        let fixed = fixed_part(without_target);
        let plan = self.via_pre(&pre, q_now, world, None, rng, |m, q_pre, rng| {
            let to_pre = m.free(q_now, q_pre, world, None, rng)?;
            let approach_path = m.line(q_pre, &pre, tip.translation, without_target, None, rng)?;
            let q_grasp = *approach_path.last().unwrap_or(q_pre);
            let up = tip.translation + Vector::Z * LIFT;
            // The lifted object is checked against the fixed world alone: a neighbour leaning
            // on it gives way in physics, as it would in a real pile (ReorientBot does not check
            // the lift at all), and the free motion after the lift holds it clear of everything.
            let lift = m.line_among(&q_grasp, tip, up, without_target, Some((&held, &fixed)), rng)?;
            let end = *lift.last().unwrap_or(&q_grasp);
            let segments = vec![
                Segment::Path(to_pre),
                Segment::Path(approach_path),
                Segment::Attach,
                Segment::Path(lift),
            ];
            Ok(Plan { segments, end, rough: m.rough_first() })
        })?;
        Ok((plan, held))
    }

    /// Put the held object down: free motion to 0.1 m above the release tip frame `tip`, down,
    /// suction off, back 0.1 m along the approach. `world` excludes the held object.
    pub fn plan_put_down(
        &mut self,
        q_now: &Joints,
        tip: &Pose,
        held: &Attached,
        world: &CollisionWorld,
        rng: &mut ChaCha8Rng,
    ) -> Result<Plan, Failure> {
        let above = Pose::from_parts(tip.translation + Vector::Z * ABOVE_RELEASE, tip.rotation);
        self.plan_insert(q_now, &above, tip, held, world, rng)
    }

    /// Place the held object in the shelf: free motion to the pre-place tip frame 0.3 m toward
    /// the robot, insert along +y to `tip`, suction off, retreat. `world` excludes the held
    /// object.
    pub fn plan_shelf_place(
        &mut self,
        q_now: &Joints,
        tip: &Pose,
        held: &Attached,
        world: &CollisionWorld,
        rng: &mut ChaCha8Rng,
    ) -> Result<Plan, Failure> {
        let tip = Pose::from_parts(tip.translation + Vector::Z * INSERT_CLEARANCE, tip.rotation);
        let pre = Pose::from_parts(tip.translation - Vector::Y * PRE_PLACE, tip.rotation);
        self.plan_insert(q_now, &pre, &tip, held, world, rng)
    }

    /// Free motion to `pre`, straight line to `tip` holding `held`, release, back off
    /// [`RELEASE_BACK_OFF`] along the cup's axis, retreat 0.1 m the way it came.
    fn plan_insert(
        &mut self,
        q_now: &Joints,
        pre: &Pose,
        tip: &Pose,
        held: &Attached,
        world: &CollisionWorld,
        rng: &mut ChaCha8Rng,
    ) -> Result<Plan, Failure> {
        self.via_pre(pre, q_now, world, Some(held), rng, |m, q_pre, rng| {
            let to_pre = m.free(q_now, q_pre, world, Some(held), rng)?;
            let insert = m.line(q_pre, pre, tip.translation, world, Some(held), rng)?;
            let q_in = *insert.last().unwrap_or(q_pre);
            // Off the object along the cup's axis first, so that the cup leaves the surface it
            // let go of rather than sliding across it where it meets it at an angle.
            let off =
                Pose::from_parts(tip.translation - tip.rotation * Vector::Z * RELEASE_BACK_OFF, tip.rotation);
            let mut back = m.line(&q_in, tip, off.translation, world, None, rng)?;
            let q_off = *back.last().unwrap_or(&q_in);
            let back_dir = (pre.translation - tip.translation).normalize_or_zero();
            let lane = m.line(&q_off, &off, off.translation + back_dir * PRE_GRASP, world, None, rng)?;
            back.extend(lane.into_iter().skip(1));
            let end = *back.last().unwrap_or(&q_in);
            Ok(Plan {
                segments: vec![
                    Segment::Path(to_pre),
                    Segment::Path(insert),
                    Segment::Release,
                    Segment::Path(back),
                ],
                end,
                rough: m.rough_first(),
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_release_configuration_ends_the_path_before_the_release() {
        let q = |v: f32| -> Joints { [v; 7] };
        let plan = Plan {
            segments: vec![
                Segment::Path(vec![q(0.0), q(0.1)]),
                Segment::Path(vec![q(0.1), q(0.2)]),
                Segment::Release,
                Segment::Path(vec![q(0.2), q(0.3)]),
            ],
            end: q(0.3),
            rough: Vec::new(),
        };
        assert_eq!(plan.release_config(), Some(q(0.2)));
        let pick = Plan {
            segments: vec![Segment::Path(vec![q(0.0), q(0.1)]), Segment::Attach],
            end: q(0.1),
            rough: Vec::new(),
        };
        assert_eq!(pick.release_config(), None);
    }
}
