//! RRT-Connect motion planning in the Panda's 7-D joint space, followed by path shortcutting and a
//! velocity-limited time parameterisation.
//!
//! # Planning
//!
//! [`rrt_connect`] (Kuffner & LaValle, 2000) grows two trees of valid configurations, one rooted at
//! the start and one at the goal. Every iteration
//!
//! 1. samples a configuration uniformly within the joint limits (or, with probability
//!    [`RrtParams::goal_bias`], takes the other tree's root);
//! 2. *extends* the active tree from its nearest node toward that sample by at most
//!    [`RrtParams::step`];
//! 3. if a node was added, *connects* the other tree to it greedily: it keeps stepping toward the
//!    new node until it either reaches it (the trees have met: a path is found) or is blocked;
//! 4. swaps the roles of the two trees, so that both of them explore.
//!
//! The trees are plain vectors of configurations with parent indices, and the nearest neighbour is
//! found by a linear scan with the Euclidean joint-space distance: with at most a few thousand
//! nodes this is cheap next to the collision checks.
//!
//! # Edges
//!
//! Configurations are only ever checked one at a time by the caller's `is_valid`, so a straight
//! joint-space edge is checked at up to `n + 1` equally spaced configurations (both ends included),
//! where `n` comes from [`EdgeResolution::substeps`]: between two consecutive checked
//! configurations no point of the robot moves by more than
//! [`EdgeResolution::max_displacement`]. Inflating the obstacles by that much in the validity
//! check therefore makes the whole continuous edge collision-free, not just its samples. A
//! validity that also reports its clearance ([`Validity`]) vouches for the sub-steps within it,
//! which are then not checked: in open space an edge costs a few checks instead of hundreds.
//!
//! # Post-processing
//!
//! The tree path is jagged, so it is shortcut: a random pair of points along the path is joined by
//! a straight edge whenever that edge is valid and shorter. [`Trajectory::from_path`] then gives
//! each segment the shortest duration that keeps every joint within its velocity limit.
//!
//! Every random choice is drawn from the [`ChaCha8Rng`] passed in, so a seed and the same inputs
//! always give the same path.

use std::collections::VecDeque;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Degrees of freedom of the Panda arm.
pub const DOF: usize = 7;

/// A joint configuration (rad).
pub type Joints = [f32; DOF];

/// What the planner asks of a configuration: whether it is valid, and how far the robot may move
/// from it and stay valid. Any `FnMut(&Joints) -> bool` is one that never vouches for more
/// than the configuration it was asked about.
pub trait Validity {
    /// `None` when `q` is invalid; otherwise a distance `d >= 0` such that every configuration
    /// at which every point of the robot is less than `d` from where it is at `q` is valid too.
    fn clearance(&mut self, q: &Joints) -> Option<f32>;
}

impl<F: FnMut(&Joints) -> bool> Validity for F {
    fn clearance(&mut self, q: &Joints) -> Option<f32> {
        self(q).then_some(0.0)
    }
}

/// Counts the queries of the validity it wraps.
struct Counted<'a, V> {
    inner: &'a mut V,
    count: usize,
}

impl<V: Validity> Validity for Counted<'_, V> {
    fn clearance(&mut self, q: &Joints) -> Option<f32> {
        self.count += 1;
        self.inner.clearance(q)
    }
}

/// Edges needing more sub-steps than this are treated as invalid instead of being checked, so a
/// degenerate [`EdgeResolution`] (zero, negative or non-finite values) cannot turn a single edge
/// check into an endless loop.
pub const MAX_SUBSTEPS: usize = 1 << 20;

/// Smallest extension step used by [`rrt_connect`]; smaller or NaN [`RrtParams::step`] values are
/// raised to it so that the greedy connection always makes progress.
pub const MIN_STEP: f32 = 1e-3;

/// Smallest slowdown factor accepted by [`Trajectory::from_path`].
pub const MIN_VELOCITY_SCALE: f32 = 1e-3;

/// Relative slack when counting sub-steps: the f32 inputs of `0.1 / 0.005` give `20.000002`,
/// which must not cost a 21st sub-step.
const SUBSTEP_TOLERANCE: f32 = 1e-5;

/// A shortcut must shorten its part of the path by at least this fraction; it keeps rounding noise
/// on nearly straight stretches from spending collision checks and adding waypoints.
const SHORTCUT_MIN_GAIN: f32 = 1e-4;

/// Joint limits and velocity limits (rad, rad/s).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct JointLimits {
    /// Lower joint limits (rad).
    pub min: Joints,
    /// Upper joint limits (rad).
    pub max: Joints,
    /// Velocity limits (rad/s), expected to be positive.
    pub max_velocity: Joints,
}

impl JointLimits {
    /// Whether every joint of `q` lies within `[min, max]` (false for NaN joints).
    pub fn contains(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| self.min[i] <= q[i] && q[i] <= self.max[i])
    }
}

/// Parameters of [`rrt_connect`].
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[must_use]
pub struct RrtParams {
    /// Largest joint-space step (Euclidean, rad) when extending a tree; default 0.3 (through a
    /// narrow gap 0.2 needed 2000-8000 iterations, 0.4 needed 400-3000).
    pub step: f32,
    /// Iterations before giving up, each one sample, one extension and one connection;
    /// default 20 000.
    pub max_iterations: usize,
    /// Random shortcuts tried on the found path; default 100.
    pub shortcut_attempts: usize,
    /// Probability of extending toward the other tree's root instead of a random sample; default 0.05.
    pub goal_bias: f32,
}

impl Default for RrtParams {
    fn default() -> Self {
        Self { step: 0.3, max_iterations: 20_000, shortcut_attempts: 100, goal_bias: 0.05 }
    }
}

impl RrtParams {
    /// Sets [`RrtParams::step`].
    pub fn step(mut self, step: f32) -> Self {
        self.step = step;
        self
    }

    /// Sets [`RrtParams::max_iterations`].
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }

    /// Sets [`RrtParams::shortcut_attempts`].
    pub fn shortcut_attempts(mut self, shortcut_attempts: usize) -> Self {
        self.shortcut_attempts = shortcut_attempts;
        self
    }

    /// Sets [`RrtParams::goal_bias`].
    pub fn goal_bias(mut self, goal_bias: f32) -> Self {
        self.goal_bias = goal_bias;
        self
    }
}

/// How finely an edge is checked: the caller supplies the per-joint "lever arm" (an upper bound,
/// metres, on how far any robot point moves per radian of that joint) and the max Cartesian
/// displacement allowed between two checked configurations.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct EdgeResolution {
    /// Per joint, an upper bound on how far any robot point moves per radian (m/rad).
    pub lever_arm: Joints,
    /// Largest Cartesian displacement of any robot point between two checked configurations (m).
    pub max_displacement: f32,
}

impl EdgeResolution {
    /// Upper bound on how far any robot point moves along the edge a->b, m:
    /// sum_i |dq_i| * lever_arm_i.
    pub fn sweep(&self, a: &Joints, b: &Joints) -> f32 {
        (0..DOF).map(|i| (b[i] - a[i]).abs() * self.lever_arm[i].abs()).sum()
    }

    /// Number of equal sub-steps so that sum_i |dq_i| * lever_arm_i / n <= max_displacement.
    ///
    /// The sum bounds how far any robot point moves along the edge, since each joint's motion
    /// moves it by at most its lever arm times the angle. The result is at least 1, also for
    /// `a == b`. Ratios within a relative 1e-5 of an integer are rounded down to it, so f32
    /// rounding of the inputs does not add a sub-step. A zero, negative or NaN `max_displacement`
    /// (or NaN lever arm) gives `usize::MAX`, which [`edge_is_valid`] rejects.
    pub fn substeps(&self, a: &Joints, b: &Joints) -> usize {
        let sweep = self.sweep(a, b);
        if sweep == 0.0 {
            return 1;
        }
        let ratio = sweep / self.max_displacement;
        if ratio.is_nan() || ratio < 0.0 {
            return usize::MAX;
        }
        // `as` saturates, so an infinite ratio becomes usize::MAX.
        ((ratio * (1.0 - SUBSTEP_TOLERANCE)).ceil() as usize).max(1)
    }
}

/// Why [`rrt_connect`] found no path.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum RrtError {
    /// The start configuration fails the validity check or the limits.
    #[error("start configuration is invalid (in collision or outside the joint limits)")]
    StartInvalid,
    /// The goal configuration fails the validity check or the limits.
    #[error("goal configuration is invalid (in collision or outside the joint limits)")]
    GoalInvalid,
    /// The trees did not connect.
    #[error("no path found within {iterations} iterations")]
    NoPath {
        /// Iterations run.
        iterations: usize,
    },
}

/// A collision-free joint path from start to goal (waypoints including both ends).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointPath {
    /// The path, from the start configuration to the goal configuration.
    pub waypoints: Vec<Joints>,
    /// RRT-Connect iterations used; 0 when the direct start-goal edge was valid.
    pub iterations: usize,
    /// Calls of the validity callback, shortcutting included.
    pub checks: usize,
}

/// Plans with RRT-Connect. `is_valid` says whether a configuration is collision-free, and may say
/// how far the robot can move from it and stay so ([`Validity`]; a closure `|q| -> bool` is one).
/// Joint limits are checked here, not by the callback. Edges (tree extensions, connections, shortcuts)
/// are valid only if every sub-step configuration from `resolution.substeps` is valid.
/// Sampling is uniform within the joint limits, from `rng`; the result is deterministic for the
/// same seed and inputs. A direct start->goal edge is tried first. After connecting, the path is
/// shortcut (`shortcut_attempts` random pairs of points along the path, replaced by a straight
/// edge when that edge is valid), also with `rng`.
///
/// Every consecutive pair of the returned waypoints passes [`edge_is_valid`] with `resolution`.
/// The start is checked before the goal, so when both are invalid the error is
/// [`RrtError::StartInvalid`].
pub fn rrt_connect(
    start: &Joints,
    goal: &Joints,
    mut is_valid: impl Validity,
    limits: &JointLimits,
    resolution: &EdgeResolution,
    params: &RrtParams,
    rng: &mut ChaCha8Rng,
) -> Result<JointPath, RrtError> {
    let mut check = Counted { inner: &mut is_valid, count: 0 };

    if !(limits.contains(start) && check.clearance(start).is_some()) {
        return Err(RrtError::StartInvalid);
    }
    if !(limits.contains(goal) && check.clearance(goal).is_some()) {
        return Err(RrtError::GoalInvalid);
    }

    let (mut waypoints, iterations) = if edge_is_valid_from(start, goal, &mut check, resolution) {
        (vec![*start, *goal], 0)
    } else {
        grow_trees(start, goal, &mut check, limits, resolution, params, rng)?
    };
    shortcut(&mut waypoints, &mut check, resolution, params.shortcut_attempts, rng);

    Ok(JointPath { waypoints, iterations, checks: check.count })
}

/// Whether the straight edge a->b is valid at the given resolution (used by rrt_connect and by
/// callers re-checking paths).
///
/// The edge is valid when the `n + 1` configurations `a + (b - a) k / n`, `k = 0..=n` (so both
/// ends) are, `n` being [`EdgeResolution::substeps`]. A configuration within the clearance
/// that `is_valid` reports for a checked one is valid without a check of its own (a point moves
/// at most `sweep / n` per sub-step). The order is `a`, `b`, then the middle of what is left
/// unvouched for, recursively: the answer depends only on the set, and a blocked edge is found
/// after a few checks instead of after walking up to the obstacle. Stops at the first invalid
/// configuration. Edges needing more than [`MAX_SUBSTEPS`] sub-steps are invalid. Joint limits
/// are not checked: the limits are a box, so an edge between two configurations within them
/// stays within them.
pub fn edge_is_valid(
    a: &Joints,
    b: &Joints,
    is_valid: &mut impl Validity,
    resolution: &EdgeResolution,
) -> bool {
    let Some(clear_a) = is_valid.clearance(a) else { return false };
    edge_is_valid_after(a, b, clear_a, is_valid, resolution)
}

/// [`edge_is_valid`] for an `a` already known to be valid (its clearance unknown).
fn edge_is_valid_from(
    a: &Joints,
    b: &Joints,
    is_valid: &mut impl Validity,
    resolution: &EdgeResolution,
) -> bool {
    edge_is_valid_after(a, b, 0.0, is_valid, resolution)
}

/// [`edge_is_valid`] for an `a` known to be valid with clearance `clear_a`.
fn edge_is_valid_after(
    a: &Joints,
    b: &Joints,
    clear_a: f32,
    is_valid: &mut impl Validity,
    resolution: &EdgeResolution,
) -> bool {
    let n = resolution.substeps(a, b);
    if n > MAX_SUBSTEPS {
        return false;
    }
    let per_step = resolution.sweep(a, b) / n as f32;
    // Sub-steps vouched for on either side of one with clearance `c`.
    // (Strictly less than `c` away: at `c` the robot may touch. The relative 1e-5 keeps an
    // exact multiple out.)
    let reach = |c: f32| {
        if per_step > 0.0 { (c / per_step * (1.0 - 1e-5)).floor().min(n as f32) as usize } else { n }
    };
    // The last sample is `b` itself rather than an interpolation that may round next to it.
    let Some(clear_b) = is_valid.clearance(b) else { return false };
    let (lo, hi) = (1 + reach(clear_a), (n - 1).saturating_sub(reach(clear_b)));
    // Sub-step ranges not yet vouched for, inclusive, widest first (breadth first).
    let mut open: VecDeque<(usize, usize)> = VecDeque::new();
    if lo <= hi {
        open.push_back((lo, hi));
    }
    while let Some((lo, hi)) = open.pop_front() {
        let k = lo + (hi - lo) / 2;
        let Some(c) = is_valid.clearance(&lerp(a, b, k as f32 / n as f32)) else { return false };
        let r = reach(c);
        if k > lo + r {
            open.push_back((lo, k - r - 1));
        }
        if k + r < hi {
            open.push_back((k + r + 1, hi));
        }
    }
    true
}

/// A tree of valid configurations; node 0 is the root.
struct Tree {
    nodes: Vec<Joints>,
    /// Parent index of each node; the root is its own parent.
    parents: Vec<usize>,
}

/// The outcome of one extension step.
enum Extension {
    /// The edge toward the target is blocked; nothing was added.
    Trapped,
    /// A node one step closer to the target was added, at this index.
    Advanced(usize),
    /// The target itself is in the tree now, at this index.
    Reached(usize),
}

impl Tree {
    fn new(root: Joints) -> Self {
        Self { nodes: vec![root], parents: vec![0] }
    }

    fn root(&self) -> Joints {
        self.nodes[0]
    }

    /// Index of the node closest to `q` (Euclidean joint-space distance, linear scan).
    fn nearest(&self, q: &Joints) -> usize {
        let mut best = (0, f32::INFINITY);
        for (i, node) in self.nodes.iter().enumerate() {
            let d = distance_squared(node, q);
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn add(&mut self, q: Joints, parent: usize) -> usize {
        self.nodes.push(q);
        self.parents.push(parent);
        self.nodes.len() - 1
    }

    /// The configurations from node `index` up to the root, both included.
    fn path_to_root(&self, mut index: usize) -> Vec<Joints> {
        let mut path = vec![self.nodes[index]];
        while index != 0 {
            index = self.parents[index];
            path.push(self.nodes[index]);
        }
        path
    }

    /// Steps from the nearest node toward `target`, by at most `step`, if that edge is valid.
    fn extend(
        &mut self,
        target: &Joints,
        step: f32,
        is_valid: &mut impl Validity,
        resolution: &EdgeResolution,
    ) -> Extension {
        let near_index = self.nearest(target);
        let near = self.nodes[near_index];
        let d = distance(&near, target);
        if d == 0.0 {
            return Extension::Reached(near_index);
        }
        let (new, reached) = if d <= step { (*target, true) } else { (lerp(&near, target, step / d), false) };
        if !edge_is_valid_from(&near, &new, is_valid, resolution) {
            return Extension::Trapped;
        }
        let new_index = self.add(new, near_index);
        if reached { Extension::Reached(new_index) } else { Extension::Advanced(new_index) }
    }

    /// Extends toward `target` until it is reached or the way is blocked. Terminates because every
    /// advance gets at least `step >= MIN_STEP` closer to the fixed target.
    fn connect(
        &mut self,
        target: &Joints,
        step: f32,
        is_valid: &mut impl Validity,
        resolution: &EdgeResolution,
    ) -> Extension {
        loop {
            match self.extend(target, step, is_valid, resolution) {
                Extension::Advanced(_) => continue,
                outcome => return outcome,
            }
        }
    }
}

/// The RRT-Connect loop proper: the path from `start` to `goal` and the iterations it took.
fn grow_trees(
    start: &Joints,
    goal: &Joints,
    is_valid: &mut impl Validity,
    limits: &JointLimits,
    resolution: &EdgeResolution,
    params: &RrtParams,
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<Joints>, usize), RrtError> {
    // `max` also replaces a NaN step.
    let step = params.step.max(MIN_STEP);
    // `active` is extended toward the sample, `other` connects to the new node; they swap every
    // iteration, and `active_is_start` remembers which way round the final path must be read.
    let mut active = Tree::new(*start);
    let mut other = Tree::new(*goal);
    let mut active_is_start = true;

    for iteration in 1..=params.max_iterations {
        // Drawn every iteration, so the random stream does not depend on the goal-bias outcome.
        let biased = rng.random::<f32>() < params.goal_bias;
        let target = if biased { other.root() } else { sample_uniform(limits, rng) };

        if let Extension::Advanced(new_index) | Extension::Reached(new_index) =
            active.extend(&target, step, is_valid, resolution)
        {
            let new = active.nodes[new_index];
            if let Extension::Reached(meet) = other.connect(&new, step, is_valid, resolution) {
                // active root .. new, then new .. other root without repeating `new`.
                let mut path = active.path_to_root(new_index);
                path.reverse();
                path.extend(other.path_to_root(meet).into_iter().skip(1));
                if !active_is_start {
                    path.reverse();
                }
                return Ok((path, iteration));
            }
        }

        std::mem::swap(&mut active, &mut other);
        active_is_start = !active_is_start;
    }
    Err(RrtError::NoPath { iterations: params.max_iterations })
}

/// A configuration drawn uniformly from the joint-limit box.
fn sample_uniform(limits: &JointLimits, rng: &mut ChaCha8Rng) -> Joints {
    // Scaling a unit sample (rather than `random_range`) cannot panic on an empty range.
    std::array::from_fn(|i| limits.min[i] + (limits.max[i] - limits.min[i]) * rng.random::<f32>())
}

/// [`rrt_connect`]'s shortcutting on its own, for a path planned with
/// `shortcut_attempts` 0: a caller that plans many paths and keeps few smooths only those it
/// keeps.
pub fn shortcut_path(
    path: &mut Vec<Joints>,
    mut is_valid: impl Validity,
    resolution: &EdgeResolution,
    attempts: usize,
    rng: &mut ChaCha8Rng,
) {
    shortcut(path, &mut is_valid, resolution, attempts, rng);
}

/// Tries `attempts` random shortcuts on `path`: two points drawn uniformly by arc length are joined
/// by a straight edge when that is shorter than the path between them and valid.
///
/// The points lie inside segments; the pieces from the preceding waypoint to the first point and
/// from the second point to the following waypoint are parts of valid edges, free along their
/// whole length, so only the new edge is checked. (Checked again they would be sampled at other
/// configurations, which can only differ within the checker's margin.) The path never gets
/// longer and its ends never move.
fn shortcut(
    path: &mut Vec<Joints>,
    is_valid: &mut impl Validity,
    resolution: &EdgeResolution,
    attempts: usize,
    rng: &mut ChaCha8Rng,
) {
    for _ in 0..attempts {
        // A single segment is already straight.
        if path.len() < 3 {
            return;
        }
        let lengths = cumulative_lengths(path);
        let total = lengths.last().copied().unwrap_or(0.0);
        let u = rng.random::<f32>() * total;
        let v = rng.random::<f32>() * total;
        let (s1, s2) = (u.min(v), u.max(v));
        let (i, p1) = point_at(path, &lengths, s1);
        let (j, p2) = point_at(path, &lengths, s2);
        if i >= j || distance(&p1, &p2) >= (s2 - s1) * (1.0 - SHORTCUT_MIN_GAIN) {
            continue;
        }
        let (before, after) = (path[i], path[j + 1]);
        // Only the new edge needs a check: `before -> p1` and `p2 -> after` are parts of edges
        // of the path, and a valid edge is free along its whole length (the checker's margin
        // covers the motion between its checked configurations). Checking them again cost
        // half the shortcut's checks and never refused one.
        if !edge_is_valid(&p1, &p2, is_valid, resolution) {
            continue;
        }
        // Waypoints i+1..=j lay between the two points, which replace them. A point landing
        // exactly on its neighbour (on a waypoint, or where the path loops back) is not repeated.
        let mut replacement: Vec<Joints> = Vec::with_capacity(2);
        for p in [p1, p2] {
            if p != *replacement.last().unwrap_or(&before) && p != after {
                replacement.push(p);
            }
        }
        path.splice(i + 1..=j, replacement);
    }
}

/// Arc length from the start of `path` to each of its waypoints.
fn cumulative_lengths(path: &[Joints]) -> Vec<f32> {
    let mut total = 0.0;
    let mut lengths = Vec::with_capacity(path.len());
    lengths.push(0.0);
    for pair in path.windows(2) {
        total += distance(&pair[0], &pair[1]);
        lengths.push(total);
    }
    lengths
}

/// The segment `k` (from `path[k]` to `path[k + 1]`) containing arc length `s`, and the point there.
/// `path` has at least two waypoints.
fn point_at(path: &[Joints], lengths: &[f32], s: f32) -> (usize, Joints) {
    // The last waypoint starting at or before `s`; zero-length segments are skipped this way.
    let k = lengths.partition_point(|&l| l <= s).saturating_sub(1).min(path.len() - 2);
    let segment = lengths[k + 1] - lengths[k];
    let t = if segment > 0.0 { ((s - lengths[k]) / segment).clamp(0.0, 1.0) } else { 0.0 };
    (k, lerp(&path[k], &path[k + 1], t))
}

/// A time-parameterised path: each waypoint with its time from start (s). Segment durations are
/// the smallest that keep every joint within its velocity limit (max_i |dq_i| / vmax_i), times
/// a `velocity_scale` in (0, 1] slowdown: duration = that / velocity_scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// The waypoints, without consecutive repeats.
    pub waypoints: Vec<Joints>,
    /// Time of each waypoint from the start (s): 0 first, then strictly increasing.
    pub times: Vec<f32>,
}

impl Trajectory {
    /// Times `path` at the joints' velocity limits, slowed down by `velocity_scale`.
    ///
    /// `velocity_scale` is clamped to `[MIN_VELOCITY_SCALE, 1]` (NaN gives the minimum, the safe
    /// side). Waypoints that repeat the previous one would need a zero duration and are dropped, so
    /// times strictly increase. Each time is rounded up so that the f32 difference of consecutive
    /// times is never below the segment's duration, otherwise rounding could let a joint exceed
    /// its limit by a hair. An empty path gives an empty trajectory. Velocity limits are expected
    /// to be positive; a zero one makes a segment that moves that joint infinitely long.
    pub fn from_path(path: &[Joints], limits: &JointLimits, velocity_scale: f32) -> Self {
        let scale = if velocity_scale.is_nan() {
            MIN_VELOCITY_SCALE
        } else {
            velocity_scale.clamp(MIN_VELOCITY_SCALE, 1.0)
        };
        let mut waypoints: Vec<Joints> = Vec::with_capacity(path.len());
        let mut times: Vec<f32> = Vec::with_capacity(path.len());
        for q in path {
            match (waypoints.last(), times.last()) {
                (Some(previous), Some(&t0)) => {
                    let dt = fastest_duration(previous, q, limits) / scale;
                    if dt > 0.0 {
                        let mut t1 = t0 + dt;
                        while t1 - t0 < dt {
                            t1 = t1.next_up();
                        }
                        waypoints.push(*q);
                        times.push(t1);
                    }
                }
                _ => {
                    waypoints.push(*q);
                    times.push(0.0);
                }
            }
        }
        Self { waypoints, times }
    }

    /// Total duration (s); 0 for an empty or single-waypoint trajectory.
    pub fn duration(&self) -> f32 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// Linear interpolation at time t (clamped to [0, duration]).
    ///
    /// `None` only for an empty trajectory; a NaN `t` gives the first waypoint.
    pub fn sample(&self, t: f32) -> Option<Joints> {
        let first = self.waypoints.first()?;
        // `max` first, so that NaN becomes 0 (`clamp` would keep NaN).
        let t = t.max(0.0).min(self.duration());
        // The segment is (i, i + 1), where i + 1 is the first waypoint timed after `t`.
        let next = self.times.partition_point(|&time| time <= t);
        let Some(i) = next.checked_sub(1) else {
            return Some(*first);
        };
        match (self.waypoints.get(i), self.waypoints.get(next), self.times.get(i), self.times.get(next)) {
            (Some(a), Some(b), Some(&t0), Some(&t1)) if t1 > t0 => Some(lerp(a, b, (t - t0) / (t1 - t0))),
            (Some(a), ..) => Some(*a),
            _ => self.waypoints.last().copied(),
        }
    }
}

/// The shortest time to move from `a` to `b` with no joint beyond its velocity limit (s).
fn fastest_duration(a: &Joints, b: &Joints, limits: &JointLimits) -> f32 {
    (0..DOF).map(|i| (b[i] - a[i]).abs() / limits.max_velocity[i]).fold(0.0, f32::max)
}

fn lerp(a: &Joints, b: &Joints, t: f32) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

fn distance_squared(a: &Joints, b: &Joints) -> f32 {
    (0..DOF).map(|i| (b[i] - a[i]) * (b[i] - a[i])).sum()
}

fn distance(a: &Joints, b: &Joints) -> f32 {
    distance_squared(a, b).sqrt()
}

/// A path's length in joint space, rad: the sum of its edges' Euclidean lengths.
pub fn path_length(path: &[Joints]) -> f32 {
    path.windows(2).map(|pair| distance(&pair[0], &pair[1])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;
    use std::time::{Duration, Instant};

    /// The Panda's joint and velocity limits (Franka datasheet).
    const PANDA: JointLimits = JointLimits {
        min: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
        max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        max_velocity: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
    };

    const START: Joints = [-1.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8];
    const GOAL: Joints = [1.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8];

    /// Unit lever arms: consecutive checked configurations are at most `max_displacement` apart in
    /// the L1 norm, hence also in every single joint.
    const RESOLUTION: EdgeResolution = EdgeResolution { lever_arm: [1.0; DOF], max_displacement: 0.02 };

    /// The wall `|q0| < 0.3`, open only below `q1 = -1`, grown by `margin` on every side.
    fn in_wall(q: &Joints, margin: f32) -> bool {
        q[0].abs() < 0.3 + margin && q[1] > -1.0 - margin
    }

    /// The validity check the planner sees. Every point of a checked edge lies within
    /// `max_displacement` (per joint) of a checked configuration, so growing the wall by that much
    /// makes each accepted edge miss the true wall entirely: this is what lets the tests re-check
    /// paths at a finer resolution and expect success, rather than hoping no corner was clipped.
    fn planner_valid(q: &Joints) -> bool {
        !in_wall(q, RESOLUTION.max_displacement)
    }

    fn truly_valid(q: &Joints) -> bool {
        !in_wall(q, 0.0)
    }

    fn finer(resolution: &EdgeResolution) -> EdgeResolution {
        EdgeResolution { max_displacement: resolution.max_displacement / 10.0, ..*resolution }
    }

    fn path_valid(
        path: &[Joints],
        mut is_valid: impl FnMut(&Joints) -> bool,
        resolution: &EdgeResolution,
    ) -> bool {
        path.windows(2).all(|pair| edge_is_valid(&pair[0], &pair[1], &mut is_valid, resolution))
    }

    /// The wall spans six of the seven dimensions and its gap lies next to q1's lower limit, so at
    /// the default 0.2 rad step the trees need 2000-8000 iterations to find it (measured over 20
    /// seeds); 0.4 rad needs 400-3000.
    fn slab_params() -> RrtParams {
        RrtParams::default().step(0.4).max_iterations(20_000)
    }

    fn plan(seed: u64, params: &RrtParams) -> Result<JointPath, RrtError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rrt_connect(&START, &GOAL, planner_valid, &PANDA, &RESOLUTION, params, &mut rng)
    }

    #[test]
    fn finds_a_valid_deterministic_path_through_the_gap() {
        let mut always = |_: &Joints| true;
        assert!(edge_is_valid(&START, &GOAL, &mut always, &RESOLUTION));
        assert!(
            !edge_is_valid(&START, &GOAL, &mut planner_valid, &RESOLUTION),
            "the wall blocks the direct edge"
        );

        let begin = Instant::now();
        let path = plan(1, &slab_params()).expect("the gap below the wall is wide open");
        eprintln!(
            "slab world: {:?}, {} iterations, {} checks, {} waypoints",
            begin.elapsed(),
            path.iterations,
            path.checks,
            path.waypoints.len()
        );

        assert_eq!(path.waypoints.first(), Some(&START));
        assert_eq!(path.waypoints.last(), Some(&GOAL));
        assert!(path.iterations > 0);
        assert!(path.waypoints.iter().all(|q| PANDA.contains(q)));
        assert!(path_valid(&path.waypoints, planner_valid, &RESOLUTION));
        assert!(path_valid(&path.waypoints, truly_valid, &finer(&RESOLUTION)));

        assert_eq!(plan(1, &slab_params()), Ok(path.clone()), "same seed, same path");
        let others: Vec<_> = (2..6).map(|seed| plan(seed, &slab_params())).collect();
        assert!(others.iter().all(|other| other.is_ok()));
        assert!(others.iter().any(|other| other.as_ref().ok() != Some(&path)), "other seeds, other paths");
    }

    #[test]
    fn a_path_shortcut_later_is_the_path_shortcut_at_once() {
        let params = slab_params();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let at_once =
            rrt_connect(&START, &GOAL, planner_valid, &PANDA, &RESOLUTION, &params, &mut rng).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let rough = rrt_connect(
            &START,
            &GOAL,
            planner_valid,
            &PANDA,
            &RESOLUTION,
            &params.shortcut_attempts(0),
            &mut rng,
        )
        .unwrap();
        assert!(rough.waypoints.len() > at_once.waypoints.len(), "the tree's path has corners to cut");
        let mut later = rough.waypoints.clone();
        shortcut_path(&mut later, planner_valid, &RESOLUTION, params.shortcut_attempts, &mut rng);
        assert_eq!(later, at_once.waypoints);
    }

    #[test]
    fn direct_edge_is_taken_when_free() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let path = rrt_connect(
            &START,
            &GOAL,
            |_: &Joints| true,
            &PANDA,
            &RESOLUTION,
            &RrtParams::default(),
            &mut rng,
        );
        let path = path.expect("free space");
        assert_eq!(path.waypoints, vec![START, GOAL]);
        assert_eq!(path.iterations, 0);
        // Start, goal, then the edge's 100 sub-steps without the start.
        assert_eq!(path.checks, 2 + RESOLUTION.substeps(&START, &GOAL));
    }

    #[test]
    fn invalid_endpoints_are_reported() {
        let params = RrtParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut run = |start: &Joints, goal: &Joints| {
            rrt_connect(start, goal, planner_valid, &PANDA, &RESOLUTION, &params, &mut rng)
        };
        let in_the_wall = [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8];
        let beyond_limits = [-1.0, 0.0, 0.0, 0.0, 0.0, 1.5, 0.8];
        let nan = [f32::NAN, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8];

        assert_eq!(run(&in_the_wall, &GOAL), Err(RrtError::StartInvalid));
        assert_eq!(run(&beyond_limits, &GOAL), Err(RrtError::StartInvalid));
        assert_eq!(run(&nan, &GOAL), Err(RrtError::StartInvalid));
        assert_eq!(run(&START, &in_the_wall), Err(RrtError::GoalInvalid));
        assert_eq!(run(&START, &beyond_limits), Err(RrtError::GoalInvalid));
        assert_eq!(run(&in_the_wall, &in_the_wall), Err(RrtError::StartInvalid));
    }

    #[test]
    fn enclosed_goal_gives_no_path_quickly() {
        // Valid: `q0 <= 0.5`, or within 0.05 of the goal (so `q0 >= 0.95`). Any edge between the two
        // regions crosses `0.5 < q0 < 0.95` with checked configurations at most 0.02 apart in q0,
        // so one of them lands in that invalid band: no edge can ever join the trees.
        let enclosed = |q: &Joints| q[0] <= 0.5 || distance(q, &GOAL) < 0.05;
        let params = RrtParams::default().max_iterations(300);
        let mut rng = ChaCha8Rng::seed_from_u64(7);

        let begin = Instant::now();
        let result = rrt_connect(&START, &GOAL, enclosed, &PANDA, &RESOLUTION, &params, &mut rng);
        eprintln!("enclosed goal: {:?}", begin.elapsed());
        assert_eq!(result, Err(RrtError::NoPath { iterations: 300 }));
        assert!(begin.elapsed() < Duration::from_secs(10));

        let no_iterations = plan(1, &slab_params().max_iterations(0));
        assert_eq!(no_iterations, Err(RrtError::NoPath { iterations: 0 }));
    }

    #[test]
    fn substeps_bound_the_displacement() {
        let resolution = EdgeResolution { lever_arm: [1.0; DOF], max_displacement: 0.005 };
        let zero = [0.0; DOF];
        let mut a = zero;
        a[0] = 0.1;
        assert_eq!(resolution.substeps(&zero, &a), 20);
        assert_eq!(resolution.substeps(&a, &zero), 20);
        // 0.6 - 0.5 is 0.100000024 in f32; the tolerance keeps this at 20.
        let (mut b, mut c) = (zero, zero);
        (b[0], c[0]) = (0.5, 0.6);
        assert_eq!(resolution.substeps(&b, &c), 20);
        assert_eq!(resolution.substeps(&a, &a), 1, "identical configurations still get one check");

        // Displacements add up over joints, weighted by lever arm: 0.1 * 1.0 + 0.1 * 0.5 = 0.15 m.
        let mut levers = resolution;
        levers.lever_arm[1] = 0.5;
        let mut d = a;
        d[1] = 0.1;
        assert_eq!(levers.substeps(&zero, &d), 30);

        // The edge is checked at both ends and at every sub-step, equally spaced.
        let mut checked = Vec::new();
        let mut record = |q: &Joints| {
            checked.push(*q);
            true
        };
        assert!(edge_is_valid(&zero, &a, &mut record, &resolution));
        assert_eq!(checked.len(), 21);
        assert_eq!((checked[0], checked[1]), (zero, a), "both ends first");
        assert!((checked[2][0] - 0.05).abs() < 1e-6, "then the midpoint");
        checked.sort_by(|p, q| p[0].total_cmp(&q[0]));
        assert!(checked.windows(2).all(|pair| (pair[1][0] - pair[0][0] - 0.005).abs() < 1e-6));

        // Degenerate resolutions reject the edge instead of looping or skipping checks.
        for max_displacement in [0.0, -1.0, f32::NAN] {
            let degenerate = EdgeResolution { max_displacement, ..resolution };
            assert_eq!(degenerate.substeps(&zero, &a), usize::MAX);
            assert!(!edge_is_valid(&zero, &a, &mut |_: &Joints| true, &degenerate));
        }
    }

    #[test]
    fn edge_answer_is_that_of_every_sample_and_blocks_are_found_early() {
        let resolution = EdgeResolution { lever_arm: [1.0; DOF], max_displacement: 0.005 };
        let (a, mut b) = ([0.0; DOF], [0.0; DOF]);
        b[0] = 0.5;
        let n = resolution.substeps(&a, &b);
        assert_eq!(n, 100);
        let checks_for = |lo: f32, hi: f32| {
            let blocked = |q: &Joints| (lo..=hi).contains(&(q[0] / 0.5));
            // Invariant: valid exactly when no sample k = 0..=n lies in the blocked interval.
            let expected = (0..=n).all(|k| !blocked(&lerp(&a, &b, k as f32 / n as f32)));
            let mut checks = 0;
            let mut valid = |q: &Joints| {
                checks += 1;
                !blocked(q)
            };
            assert_eq!(edge_is_valid(&a, &b, &mut valid, &resolution), expected, "block {lo}..{hi}");
            checks
        };
        for (lo, hi) in [(0.7, 0.72), (0.0, 0.001), (0.999, 1.0), (0.333, 0.334), (0.5, 0.5), (2.0, 3.0)] {
            checks_for(lo, hi);
        }
        // Blocks 3 samples wide anywhere inside: walking from `a` takes 51 checks on average.
        let starts = 1..=96;
        let total: usize =
            starts.clone().map(|k| checks_for(k as f32 / 100.0 - 1e-4, (k + 2) as f32 / 100.0 + 1e-4)).sum();
        let mean = total as f32 / starts.count() as f32;
        assert!(mean < 25.0, "{mean} checks on average to find a block");
    }

    /// Blocks `q[0]` in `lo..=hi` and reports the true distance to it as clearance.
    struct Slab {
        lo: f32,
        hi: f32,
        checks: usize,
    }

    impl Validity for Slab {
        fn clearance(&mut self, q: &Joints) -> Option<f32> {
            self.checks += 1;
            let x = q[0];
            (!(self.lo..=self.hi).contains(&x)).then_some(if x < self.lo { self.lo - x } else { x - self.hi })
        }
    }

    #[test]
    fn clearance_vouches_for_sub_steps_without_changing_the_answer() {
        let resolution = EdgeResolution { lever_arm: [1.0; DOF], max_displacement: 0.005 };
        let (a, mut b) = ([0.0; DOF], [0.0; DOF]);
        b[0] = 0.5;
        let n = resolution.substeps(&a, &b);
        for (lo, hi) in [(0.2, 0.201), (0.6, 0.7), (0.0525, 0.0526), (-0.2, -0.1), (0.49, 0.6)] {
            let expected = (0..=n).all(|k| !(lo..=hi).contains(&lerp(&a, &b, k as f32 / n as f32)[0]));
            let mut slab = Slab { lo, hi, checks: 0 };
            assert_eq!(edge_is_valid(&a, &b, &mut slab, &resolution), expected, "slab {lo}..{hi}");
            if expected {
                // Clear by 0.1 m or more on both sides: a handful of checks, not 101.
                assert!(slab.checks < 15, "{} checks for slab {lo}..{hi}", slab.checks);
            }
        }
    }

    #[test]
    fn trajectory_respects_velocity_limits() {
        let scale = 0.5;
        let mut path = vec![START, [-1.0, -1.5, 0.4, -1.5, 0.0, 1.5, 0.8]];
        path.push(path[1]); // a repeated waypoint is dropped
        path.extend([[0.0, -1.4, 0.4, -2.0, 1.0, 1.0, 0.0], GOAL]);
        let trajectory = Trajectory::from_path(&path, &PANDA, scale);

        assert_eq!(trajectory.waypoints, vec![path[0], path[1], path[3], path[4]]);
        assert_eq!(trajectory.times.len(), trajectory.waypoints.len());
        assert_eq!(trajectory.times[0], 0.0);
        assert!(trajectory.times.windows(2).all(|t| t[1] > t[0]));
        for (q, t) in trajectory.waypoints.windows(2).zip(trajectory.times.windows(2)) {
            let dt = t[1] - t[0];
            let speed = |i: usize| (q[1][i] - q[0][i]).abs() / dt / PANDA.max_velocity[i];
            assert!((0..DOF).all(|i| speed(i) <= scale * (1.0 + 1e-5)), "no joint above its scaled limit");
            // ... and the segment is no longer than needed: some joint is at its scaled limit.
            assert!((0..DOF).any(|i| speed(i) >= scale * (1.0 - 1e-4)));
        }
        // The first segment moves joint 1 by 1.5 rad at 2.175 * 0.5 rad/s.
        assert!((trajectory.times[1] - 1.5 / (2.175 * 0.5)).abs() < 1e-5);

        let duration = trajectory.duration();
        assert_eq!(duration, trajectory.times[3]);
        assert_eq!(trajectory.sample(0.0), Some(START));
        assert_eq!(trajectory.sample(duration), Some(GOAL));
        assert_eq!(trajectory.sample(-1.0), Some(START));
        assert_eq!(trajectory.sample(duration + 1.0), Some(GOAL));
        assert_eq!(trajectory.sample(f32::NAN), Some(START));
        assert_eq!(trajectory.sample(trajectory.times[2]), Some(path[3]));
        for k in 0..3 {
            let (a, b) = (trajectory.waypoints[k], trajectory.waypoints[k + 1]);
            let middle = trajectory.sample((trajectory.times[k] + trajectory.times[k + 1]) / 2.0);
            let middle = middle.expect("not empty");
            assert!((0..DOF).all(|i| (middle[i] - (a[i] + b[i]) / 2.0).abs() < 1e-5));
        }
    }

    #[test]
    fn trajectory_edge_cases() {
        let empty = Trajectory::from_path(&[], &PANDA, 1.0);
        assert!(empty.waypoints.is_empty() && empty.times.is_empty());
        assert_eq!(empty.duration(), 0.0);
        assert_eq!(empty.sample(0.0), None);

        let single = Trajectory::from_path(&[START, START], &PANDA, 1.0);
        assert_eq!(single.times, vec![0.0]);
        assert_eq!(single.duration(), 0.0);
        assert_eq!(single.sample(1.0), Some(START));

        // Out-of-range scales are clamped rather than producing zero or infinite times.
        let full = Trajectory::from_path(&[START, GOAL], &PANDA, 1.0).duration();
        assert_eq!(Trajectory::from_path(&[START, GOAL], &PANDA, 3.0).duration(), full);
        for scale in [0.0, -1.0, f32::NAN] {
            let slowest = Trajectory::from_path(&[START, GOAL], &PANDA, scale).duration();
            assert!(slowest.is_finite() && (slowest - full / MIN_VELOCITY_SCALE).abs() < 1e-2);
        }
    }

    #[test]
    fn planned_path_times_within_limits() {
        let path = plan(3, &slab_params()).expect("solvable");
        let trajectory = Trajectory::from_path(&path.waypoints, &PANDA, 1.0);
        assert_eq!(trajectory.sample(trajectory.duration()), Some(GOAL));
        for (q, t) in trajectory.waypoints.windows(2).zip(trajectory.times.windows(2)) {
            let dt = t[1] - t[0];
            assert!((0..DOF).all(|i| (q[1][i] - q[0][i]).abs() / dt <= PANDA.max_velocity[i] * (1.0 + 1e-5)));
        }
    }

    #[test]
    fn shortcutting_shortens_and_stays_valid() {
        // Same seed, so the tree search draws the same numbers and finds the same raw path; only
        // the shortcutting differs.
        let raw = plan(4, &slab_params().shortcut_attempts(0)).expect("solvable");
        let short = plan(4, &slab_params().shortcut_attempts(200)).expect("solvable");
        assert_eq!(raw.iterations, short.iterations);
        assert!(path_length(&short.waypoints) <= path_length(&raw.waypoints));
        assert!(short.waypoints.len() < raw.waypoints.len());
        assert!(path_valid(&short.waypoints, planner_valid, &RESOLUTION));
        assert!(path_valid(&short.waypoints, truly_valid, &finer(&RESOLUTION)));

        // A valid zigzag under the wall, shortcut one attempt at a time.
        let zigzag = vec![
            START,
            [-1.0, -1.5, 0.5, -1.5, 0.5, 1.5, 0.8],
            [-0.6, -1.2, -0.5, -1.0, -0.5, 1.0, 0.8],
            [0.0, -1.5, 0.5, -1.5, 0.5, 1.5, 0.0],
            [0.6, -1.2, -0.5, -1.0, -0.5, 1.0, 0.8],
            [1.0, -1.5, 0.5, -1.5, 0.5, 1.5, 0.8],
            GOAL,
        ];
        assert!(path_valid(&zigzag, planner_valid, &RESOLUTION));
        for seed in 0..5 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut path = zigzag.clone();
            let mut length = path_length(&path);
            for _ in 0..100 {
                shortcut(&mut path, &mut planner_valid, &RESOLUTION, 1, &mut rng);
                let shorter = path_length(&path);
                assert!(shorter <= length * (1.0 + 1e-6), "never longer: {shorter} > {length}");
                length = shorter;
            }
            assert!(length < 0.9 * path_length(&zigzag), "seed {seed}: {length}");
            assert_eq!((path.first(), path.last()), (Some(&START), Some(&GOAL)));
            assert!(path_valid(&path, planner_valid, &RESOLUTION));
            assert!(path_valid(&path, truly_valid, &finer(&RESOLUTION)));
        }
    }
}
