//! The Panda's collision model: capsules along the kinematic skeleton, the suction tool, and an
//! optionally held object, checked with parry against obstacles and against the arm itself.
//!
//! Each DH row `(a, d, alpha)` moves along `x` by `a`, then along the next joint's `z` by `d`;
//! both legs are fixed in the previous link's frame, so each becomes one capsule of that link.
//! Radii cover the Panda's housings (0.06-0.09 m). The suction tool is a 0.03 m-radius capsule
//! from the flange to 3 cm short of the tip plus the cup (0.01 m) to the tip; the last 5 mm are
//! left out so the cup may touch the surface it grasps.
//!
//! Self-collision is checked between capsules of links at least [`SELF_GAP`] apart along the
//! chain: nearer links touch by construction at their joints, as in a MoveIt SRDF's disabled
//! adjacent pairs.

use std::sync::OnceLock;

use math::{Pose, Vector};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query;
use parry3d::shape::{Capsule, SharedShape};

use crate::panda::{DH, FRAME_COUNT, TIP, TOOL_LENGTH, frames};
use crate::rrt::{DOF, Joints, Validity};

/// Links closer than this along the chain are not checked against each other.
pub const SELF_GAP: usize = 4;
/// How far a held object may press into its support where contact is expected (it reaches or
/// leaves a resting contact), m: ReorientBot's margin.
pub const HELD_CONTACT_TOLERANCE: f32 = 0.01;

/// A capsule fixed in frame `link`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkCapsule {
    /// Frame index (0 base, 1..=7 links, 9 tip).
    pub link: usize,
    /// Segment start in the link frame.
    pub a: Vector,
    /// Segment end in the link frame.
    pub b: Vector,
    /// Radius, m.
    pub radius: f32,
}

/// Capsule radius per frame (index = frame), m.
const LINK_RADIUS: [f32; DOF + 1] = [0.09, 0.08, 0.075, 0.07, 0.065, 0.06, 0.06, 0.055];

/// The arm's and tool's capsules.
pub fn panda_capsules() -> Vec<LinkCapsule> {
    let mut caps = Vec::new();
    for (row, &(a, d, alpha)) in DH.iter().enumerate() {
        let link = row; // DH row `row` is fixed in frame `row`.
        let radius = LINK_RADIUS[link];
        let corner = Vector::new(a, 0.0, 0.0);
        if a != 0.0 {
            caps.push(LinkCapsule { link, a: Vector::ZERO, b: corner, radius });
        }
        if d != 0.0 {
            // The next z axis, in this frame, is RotX(alpha) * z.
            let z_next = Vector::new(0.0, -alpha.sin(), alpha.cos());
            // The base column stands on the floor (z = 0): start it one radius up so that the
            // fixed base never "collides" with the floor it stands on.
            let start = if link == 0 { corner + z_next * (radius + 0.01) } else { corner };
            caps.push(LinkCapsule { link, a: start, b: corner + z_next * d, radius });
        }
    }
    // Tool, in the tip frame (z = approach, tip at the origin).
    caps.push(LinkCapsule {
        link: TIP,
        a: Vector::new(0.0, 0.0, -TOOL_LENGTH),
        b: Vector::new(0.0, 0.0, -0.03),
        radius: 0.03,
    });
    caps.push(LinkCapsule {
        link: TIP,
        a: Vector::new(0.0, 0.0, -0.03),
        // The end cap's sphere reaches one radius past `b`: the cup ends 5 mm short of the tip.
        b: Vector::new(0.0, 0.0, -0.015),
        radius: 0.01,
    });
    caps
}

/// Chain position of a frame for the self-collision gap: the tool counts as one link beyond 7,
/// so it is checked against the forearm (link 4) and everything before it.
fn chain_index(link: usize) -> usize {
    if link == TIP { DOF + 1 } else { link }
}

/// A fixed obstacle.
#[derive(Clone)]
pub struct Obstacle {
    /// Caller's id, reported in [`Contact`].
    pub id: u32,
    /// World pose.
    pub pose: Pose,
    /// Convex (or any parry) shape.
    pub shape: SharedShape,
    aabb: Aabb,
}

/// Obstacles the arm must avoid.
#[derive(Clone, Default)]
pub struct CollisionWorld {
    obstacles: Vec<Obstacle>,
    /// The obstacles' boxes in a tree (leaf `i`: obstacle `i`), built by the first query after
    /// a change: a check asks it once per capsule instead of testing every box.
    tree: OnceLock<Bvh>,
}

impl CollisionWorld {
    /// No obstacles.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an obstacle with the caller's `id`.
    pub fn add(&mut self, id: u32, pose: Pose, shape: SharedShape) {
        let aabb = shape.compute_aabb(&pose);
        self.obstacles.push(Obstacle { id, pose, shape, aabb });
        self.tree = OnceLock::new();
    }

    /// Removes every obstacle with this id (e.g. the object about to be grasped).
    pub fn remove(&mut self, id: u32) {
        self.obstacles.retain(|o| o.id != id);
        self.tree = OnceLock::new();
    }

    /// Keeps the obstacles whose id passes `keep`.
    pub fn retain(&mut self, mut keep: impl FnMut(u32) -> bool) {
        self.obstacles.retain(|o| keep(o.id));
        self.tree = OnceLock::new();
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The obstacles whose boxes intersect `aabb`, in the order they were added.
    fn touching(&self, aabb: &Aabb) -> impl Iterator<Item = &Obstacle> {
        let mut hits: Vec<u32> = Vec::new();
        if !self.obstacles.is_empty() {
            let tree = self.tree.get_or_init(|| {
                let boxes: Vec<Aabb> = self.obstacles.iter().map(|o| o.aabb).collect();
                Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes)
            });
            hits.extend(tree.intersect_aabb(aabb));
            hits.sort_unstable();
        }
        hits.into_iter().map(|i| &self.obstacles[i as usize])
    }
}

/// An object held by the suction cup: convex parts with poses relative to the tip frame.
#[derive(Clone, Default)]
pub struct Attached {
    /// Parts relative to the tip.
    pub parts: Vec<(Pose, SharedShape)>,
}

/// What a configuration collides with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    /// Two links of the arm.
    SelfCollision {
        /// Frame of one.
        link_a: usize,
        /// Frame of the other.
        link_b: usize,
    },
    /// A link and an obstacle.
    Obstacle {
        /// Frame of the link.
        link: usize,
        /// Obstacle id.
        obstacle: u32,
    },
    /// The held object and a link of the arm.
    HeldOnArm {
        /// Frame of the link.
        link: usize,
    },
    /// The held object and an obstacle.
    Held {
        /// Obstacle id.
        obstacle: u32,
    },
}

/// Collision checks for the Panda.
#[derive(Clone)]
pub struct RobotChecker {
    capsules: Vec<LinkCapsule>,
    self_pairs: Vec<(usize, usize)>,
    margin: f32,
    held_tolerance: f32,
}

impl Default for RobotChecker {
    fn default() -> Self {
        Self::new()
    }
}

impl RobotChecker {
    /// The Panda with the suction tool.
    pub fn new() -> Self {
        let capsules = panda_capsules();
        let mut self_pairs = Vec::new();
        for i in 0..capsules.len() {
            for j in i + 1..capsules.len() {
                if chain_index(capsules[j].link).abs_diff(chain_index(capsules[i].link)) >= SELF_GAP {
                    self_pairs.push((i, j));
                }
            }
        }
        Self { capsules, self_pairs, margin: 0.0, held_tolerance: 0.0 }
    }

    /// Requires `margin` metres of clearance between the robot (and a held object) and every
    /// obstacle. A planner that checks an edge at configurations at most `2 * margin` apart in
    /// Cartesian space ([`crate::panda::edge_resolution`]) then knows the whole edge is free:
    /// every point of the motion is within `margin` of a checked position.
    #[must_use]
    pub fn with_margin(mut self, margin: f32) -> Self {
        self.margin = margin.max(0.0);
        self
    }

    /// Lets a held object penetrate obstacles by up to `depth` metres: an object lifted out of a
    /// pile or lowered onto a table starts or ends in resting contact (ReorientBot allows 1-2 cm
    /// at contact). Takes precedence over the margin for the held object.
    #[must_use]
    pub fn with_held_tolerance(mut self, depth: f32) -> Self {
        self.held_tolerance = depth.max(0.0);
        self
    }

    /// World-frame capsules at configuration `q`.
    pub fn capsules_at(&self, q: &Joints) -> Vec<(usize, Capsule)> {
        self.capsules_in(&frames(q))
    }

    /// World-frame capsules for the frames `f` of a configuration.
    fn capsules_in(&self, f: &[Pose; FRAME_COUNT]) -> Vec<(usize, Capsule)> {
        self.capsules
            .iter()
            .map(|c| {
                let t = f[c.link];
                (c.link, Capsule::new(t.transform_point(c.a), t.transform_point(c.b), c.radius))
            })
            .collect()
    }

    /// The first contact at `q` (arm, tool and `held` object against `world` and the arm
    /// against itself), or `Ok` when the configuration is collision-free.
    pub fn check(&self, q: &Joints, world: &CollisionWorld, held: Option<&Attached>) -> Result<(), Contact> {
        let f = frames(q);
        self.first_contact(&f[TIP], &self.capsules_in(&f), world, held)
    }

    /// [`RobotChecker::check`] for the tip frame and capsules of a configuration.
    fn first_contact(
        &self,
        tip: &Pose,
        caps: &[(usize, Capsule)],
        world: &CollisionWorld,
        held: Option<&Attached>,
    ) -> Result<(), Contact> {
        for &(i, j) in &self.self_pairs {
            if capsule_distance(&caps[i].1, &caps[j].1) <= 0.0 {
                return Err(Contact::SelfCollision { link_a: caps[i].0, link_b: caps[j].0 });
            }
        }
        for (link, cap) in caps {
            if let Some(obstacle) = self.obstacle_near(cap, world) {
                return Err(Contact::Obstacle { link: *link, obstacle });
            }
        }
        match held {
            Some(held) => self.held_contact(tip, caps, world, held),
            None => Ok(()),
        }
    }

    /// The first obstacle of `world` within the margin of `cap`.
    fn obstacle_near(&self, cap: &Capsule, world: &CollisionWorld) -> Option<u32> {
        let inflated = Capsule::new(cap.segment.a, cap.segment.b, cap.radius + self.margin);
        let aabb = inflated.aabb(&Pose::IDENTITY);
        world
            .touching(&aabb)
            .find(|o| {
                capsule_aabb_distance(&inflated, &o.aabb) <= 0.0
                    && intersects(&inflated, &Pose::IDENTITY, o.shape.as_ref(), &o.pose)
            })
            .map(|o| o.id)
    }

    /// The first contact of `held` at `q` (against `world`, or swung into the arm), or `Ok`:
    /// the part of [`RobotChecker::check`] about the held object, for a caller that checks the
    /// held object against other obstacles than the arm (a lift past objects that give way).
    pub fn check_held(&self, q: &Joints, world: &CollisionWorld, held: &Attached) -> Result<(), Contact> {
        let f = frames(q);
        self.held_contact(&f[TIP], &self.capsules_in(&f), world, held)
    }

    fn held_contact(
        &self,
        tip: &Pose,
        caps: &[(usize, Capsule)],
        world: &CollisionWorld,
        held: &Attached,
    ) -> Result<(), Contact> {
        for (rel, shape) in &held.parts {
            let pose = *tip * *rel;
            let bounds = shape.compute_aabb(&pose);
            // The held object must not swing into the arm (the cup itself holds it).
            for (link, cap) in caps.iter().filter(|(link, _)| *link != TIP) {
                if capsule_aabb_distance(cap, &bounds) <= 0.0
                    && intersects(shape.as_ref(), &pose, cap, &Pose::IDENTITY)
                {
                    return Err(Contact::HeldOnArm { link: *link });
                }
            }
            let aabb = bounds.loosened(self.margin);
            for o in world.touching(&aabb) {
                let hit = if self.held_tolerance > 0.0 {
                    penetrates(shape.as_ref(), &pose, o.shape.as_ref(), &o.pose, self.held_tolerance)
                } else {
                    closer_than(shape.as_ref(), &pose, o.shape.as_ref(), &o.pose, self.margin)
                };
                if hit {
                    return Err(Contact::Held { obstacle: o.id });
                }
            }
        }
        Ok(())
    }

    /// How far every point of the robot and of `held` may move from where it is at `q` with the
    /// configuration still passing [`RobotChecker::check`]: `None` when `q` fails it, else a
    /// lower bound on that distance, at most `limit` (pairs farther apart are not measured).
    /// Obstacles must keep the margin, so they count with their distance less the margin; the
    /// fixed base column does not count against them. Two parts of the robot (the held object
    /// among them) count with their distance. A held object allowed to penetrate
    /// ([`RobotChecker::with_held_tolerance`]) gives 0: that test is not a distance.
    pub fn clearance(
        &self,
        q: &Joints,
        world: &CollisionWorld,
        held: Option<&Attached>,
        limit: f32,
    ) -> Option<f32> {
        let f = frames(q);
        let caps = self.capsules_in(&f);
        self.first_contact(&f[TIP], &caps, world, held).ok()?;
        if limit.is_nan() || limit <= 0.0 || (held.is_some() && self.held_tolerance > 0.0) {
            return Some(0.0);
        }
        let mut clear = limit;
        let me = Pose::IDENTITY;
        // Two parts of the robot: in the frame of the nearer one to the base, the other moves
        // only by the joints between them, so by no more than any point moves in the world.
        for &(i, j) in &self.self_pairs {
            clear = clear.min(capsule_distance(&caps[i].1, &caps[j].1).max(0.0));
        }
        // Obstacles nearest first by a lower bound on their distance (to their boxes), so
        // that `clear` shrinks early and the farther ones need no exact query.
        let mut near: Vec<(f32, &Obstacle)> = Vec::new();
        let mut to_obstacles = |shape: &dyn parry3d::shape::Shape, pose: &Pose, clear: &mut f32| {
            let bounds = shape.compute_aabb(pose);
            let reach = bounds.loosened(self.margin + *clear);
            let lower = |o: &Obstacle| match shape.as_capsule() {
                Some(cap) if *pose == Pose::IDENTITY => capsule_aabb_distance(cap, &o.aabb),
                _ => aabb_distance(&bounds, &o.aabb),
            };
            near.clear();
            near.extend(world.touching(&reach).map(|o| (lower(o), o)));
            near.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            for &(lower, o) in &near {
                if lower - self.margin >= *clear {
                    break;
                }
                // Distance and intersection queries may disagree by rounding at the margin: a
                // pair the check passed but measured inside it vouches for nothing.
                *clear = clear.min(distance(shape, pose, o.shape.as_ref(), &o.pose) - self.margin).max(0.0);
            }
        };
        // The base column (frame 0) never moves: its distance to obstacles stays what `check`
        // accepted.
        for (_, cap) in caps.iter().filter(|(link, _)| *link != 0) {
            to_obstacles(cap, &me, &mut clear);
        }
        if let Some(held) = held {
            for (rel, shape) in &held.parts {
                let pose = f[TIP] * *rel;
                let aabb = shape.compute_aabb(&pose);
                for (_, cap) in caps.iter().filter(|(link, _)| *link != TIP) {
                    if capsule_aabb_distance(cap, &aabb) < clear {
                        clear = clear.min(distance(shape.as_ref(), &pose, cap, &me));
                    }
                }
                to_obstacles(shape.as_ref(), &pose, &mut clear);
            }
        }
        Some(clear.max(0.0))
    }

    /// Whether the tool and `held` (the parts fixed to the tip frame) pass the check with the
    /// tip frame at `tip`, whatever the arm's posture: when they do not, no configuration that
    /// reaches `tip` does.
    pub fn tool_clear(&self, tip: &Pose, world: &CollisionWorld, held: Option<&Attached>) -> bool {
        let tool: Vec<(usize, Capsule)> = self
            .capsules
            .iter()
            .filter(|c| c.link == TIP)
            .map(|c| (TIP, Capsule::new(tip.transform_point(c.a), tip.transform_point(c.b), c.radius)))
            .collect();
        let clear = tool.iter().all(|(_, cap)| self.obstacle_near(cap, world).is_none());
        clear && held.is_none_or(|h| self.held_contact(tip, &tool, world, h).is_ok())
    }

    /// This checker in `world` holding `held`, as the planner's [`Validity`].
    pub fn in_world<'a>(&'a self, world: &'a CollisionWorld, held: Option<&'a Attached>) -> CheckerIn<'a> {
        CheckerIn { checker: self, world, held }
    }
}

/// A [`RobotChecker`] in one world with one held object, as the planner's [`Validity`]: it
/// reports clearance up to [`CLEARANCE_LIMIT`].
pub struct CheckerIn<'a> {
    checker: &'a RobotChecker,
    world: &'a CollisionWorld,
    held: Option<&'a Attached>,
}

/// Clearance larger than this is not measured, m: farther pairs cost no distance query.
pub const CLEARANCE_LIMIT: f32 = 0.1;

impl Validity for CheckerIn<'_> {
    fn clearance(&mut self, q: &Joints) -> Option<f32> {
        self.checker.clearance(q, self.world, self.held, CLEARANCE_LIMIT)
    }
}

/// Signed distance between two capsules' surfaces (negative: they overlap): the distance
/// between their segments less both radii.
fn capsule_distance(a: &Capsule, b: &Capsule) -> f32 {
    segment_distance(a.segment.a, a.segment.b, b.segment.a, b.segment.b) - a.radius - b.radius
}

/// Distance between the segments `p0 p1` and `q0 q1`: the closest points `p0 + s d1` and
/// `q0 + t d2`, `s, t` in [0, 1], minimise `|r + s d1 - t d2|^2` with `r = p0 - q0` (Ericson,
/// Real-Time Collision Detection, 5.1.9).
fn segment_distance(p0: Vector, p1: Vector, q0: Vector, q1: Vector) -> f32 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    const EPS: f32 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            // Parallel segments: any s will do; take 0.
            let s = if denom > EPS { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    ((p0 + d1 * s) - (q0 + d2 * t)).length()
}

/// Distance from the segment `a b` to the box of half extents `half` centred at the origin,
/// axes aligned: with `p(t) = a + t (b - a)`, the squared distance
/// `f(t) = sum_i max(0, |p_i(t)| - half_i)^2` is convex and, between the `t` where `p(t)`
/// crosses a face's plane, one quadratic `sum_(i outside) (p_i(t) - face_i)^2`; the least of
/// each piece's minimum is the distance. Against an obstacle's bounding box it is a lower bound
/// on the distance to the obstacle, which spares the exact query of every obstacle it puts out
/// of reach.
fn segment_box_distance(a: Vector, b: Vector, half: Vector) -> f32 {
    let d = b - a;
    let mut cuts = [0.0f32; 8];
    let mut n = 2;
    cuts[1] = 1.0;
    for i in 0..3 {
        if d[i] != 0.0 {
            for face in [-half[i], half[i]] {
                let t = (face - a[i]) / d[i];
                if t > 0.0 && t < 1.0 {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
    }
    let cuts = &mut cuts[..n];
    cuts.sort_unstable_by(f32::total_cmp);
    let outside = |p: Vector| (p.abs() - half).max(Vector::ZERO).length_squared();
    let mut best = f32::INFINITY;
    for piece in cuts.windows(2) {
        let (t0, t1) = (piece[0], piece[1]);
        let mid = a + d * (0.5 * (t0 + t1));
        // f(t) = sum (a_i - face_i + t d_i)^2 on this piece: f'(t) = 0 at -sum d_i (a_i -
        // face_i) / sum d_i^2.
        let (mut dd, mut dr) = (0.0, 0.0);
        for i in 0..3 {
            let face = if mid[i] > half[i] {
                half[i]
            } else if mid[i] < -half[i] {
                -half[i]
            } else {
                continue;
            };
            dd += d[i] * d[i];
            dr += d[i] * (a[i] - face);
        }
        let t = if dd > 0.0 { (-dr / dd).clamp(t0, t1) } else { t0 };
        best = best.min(outside(a + d * t));
    }
    best.sqrt()
}

/// The signed distance from `cap` to the box `aabb`: a lower bound on its distance to anything
/// inside the box.
fn capsule_aabb_distance(cap: &Capsule, aabb: &Aabb) -> f32 {
    let c = aabb.center();
    segment_box_distance(cap.segment.a - c, cap.segment.b - c, aabb.half_extents()) - cap.radius
}

/// The distance between two boxes: a lower bound on the distance between anything inside them.
fn aabb_distance(a: &Aabb, b: &Aabb) -> f32 {
    (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO).length()
}

/// Distance between two shapes; 0 when parry cannot tell (vouching for nothing).
fn distance(a: &dyn parry3d::shape::Shape, pa: &Pose, b: &dyn parry3d::shape::Shape, pb: &Pose) -> f32 {
    query::distance(pa, a, pb, b).map(|d| d.distance).unwrap_or(0.0).max(0.0)
}

/// Whether two shapes are within `margin` (intersecting when 0); undecidable pairs collide.
fn closer_than(
    a: &dyn parry3d::shape::Shape,
    pa: &Pose,
    b: &dyn parry3d::shape::Shape,
    pb: &Pose,
    margin: f32,
) -> bool {
    if margin <= 0.0 {
        return intersects(a, pa, b, pb);
    }
    query::distance(pa, a, pb, b).map(|d| d.distance < margin).unwrap_or(true)
}

/// Whether two shapes overlap by more than `depth`; undecidable pairs collide.
fn penetrates(
    a: &dyn parry3d::shape::Shape,
    pa: &Pose,
    b: &dyn parry3d::shape::Shape,
    pb: &Pose,
    depth: f32,
) -> bool {
    match query::contact(pa, a, pb, b, 0.0) {
        Ok(Some(c)) => c.dist < -depth,
        Ok(None) => false,
        Err(_) => true,
    }
}

/// Intersection test that treats a shape pair parry cannot decide as a collision.
fn intersects(a: &dyn parry3d::shape::Shape, pa: &Pose, b: &dyn parry3d::shape::Shape, pb: &Pose) -> bool {
    query::intersection_test(pa, a, pb, b).map(|r| r.intersecting).unwrap_or(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::HOME;

    #[test]
    fn capsule_distances_are_those_of_their_closest_points() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let point = |rng: &mut rand_chacha::ChaCha8Rng| {
            Vector::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3))
        };
        for k in 0..2000 {
            let (p0, q0) = (point(&mut rng), point(&mut rng));
            // Some segments parallel, some degenerate to points.
            let p1 = match k % 4 {
                0 => p0,
                _ => point(&mut rng),
            };
            let q1 = match k % 4 {
                1 => q0 + (p1 - p0) * 0.5,
                _ => point(&mut rng),
            };
            let a = Capsule::new(p0, p1, rng.random_range(0.01..0.1));
            let b = Capsule::new(q0, q1, rng.random_range(0.01..0.1));
            let ours = capsule_distance(&a, &b);
            // The segments' distance by brute force over 101 x 101 pairs of points, which no
            // closest pair beats and which is within a grid step of it.
            let along = |p: Vector, q: Vector, i: usize| p + (q - p) * (i as f32 / 100.0);
            let brute = (0..=100)
                .flat_map(|i| (0..=100).map(move |j| (i, j)))
                .map(|(i, j)| (along(p0, p1, i) - along(q0, q1, j)).length())
                .fold(f32::INFINITY, f32::min)
                - a.radius
                - b.radius;
            let step = ((p1 - p0).length() + (q1 - q0).length()) / 100.0;
            assert!(ours <= brute + 1e-5 && ours >= brute - step, "{k}: {ours} against {brute}");
        }
    }

    #[test]
    fn capsule_box_distances_are_those_of_their_closest_points_and_bound_parrys() {
        use parry3d::query::PointQuery;
        use parry3d::shape::Cuboid;
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut r = |lo: f32, hi: f32| rng.random_range(lo..hi);
        let (mut apart, mut overlapping) = (0, 0);
        for k in 0..3000 {
            let p0 = Vector::new(r(-0.3, 0.3), r(-0.3, 0.3), r(-0.3, 0.3));
            // Some segments are points, some parallel to a face.
            let p1 = match k % 5 {
                0 => p0,
                1 => p0 + Vector::new(r(-0.3, 0.3), 0.0, 0.0),
                _ => Vector::new(r(-0.3, 0.3), r(-0.3, 0.3), r(-0.3, 0.3)),
            };
            let cap = Capsule::new(p0, p1, r(0.0, 0.08));
            let half = Vector::new(r(0.005, 0.2), r(0.005, 0.2), r(0.005, 0.2));
            let centre = Vector::new(r(-0.1, 0.1), r(-0.1, 0.1), r(-0.1, 0.1));
            let aabb = Aabb::new(centre - half, centre + half);
            let ours = capsule_aabb_distance(&cap, &aabb);
            // The least of 1001 points' exact distances to the box: no closest point beats
            // it, and it is within half a step of the closest.
            let (cuboid, at) = (Cuboid::new(half), Pose::from_translation(centre));
            let brute = (0..=1000)
                .map(|i| cuboid.distance_to_point(&at, p0 + (p1 - p0) * (i as f32 / 1000.0), true))
                .fold(f32::INFINITY, f32::min)
                - cap.radius;
            let step = (p1 - p0).length() / 1000.0;
            if brute > 0.0 {
                apart += 1;
                assert!(ours <= brute + 1e-5 && ours >= brute - step - 1e-6, "{k}: {ours} against {brute}");
                // A bound parry's answer never undercuts, so pruning by it changes no answer
                // (GJK errs the other way here, by up to a millimetre).
                let parrys = distance(&cap, &Pose::IDENTITY, &cuboid, &at);
                assert!(ours <= parrys + 1e-6, "{k}: {ours} against parry's {parrys}");
            } else {
                overlapping += 1;
                assert!(ours <= 1e-5, "{k}: {ours} for overlapping shapes");
            }
        }
        assert!(apart > 500 && overlapping > 500, "{apart} apart, {overlapping} overlapping");
    }

    #[test]
    fn skeleton_capsules_follow_the_frames() {
        let checker = RobotChecker::new();
        let caps = checker.capsules_at(&HOME);
        let f = frames(&HOME);
        // Upper arm from the shoulder to joint 3's origin; forearm ends at the wrist (joint 5).
        let ends: Vec<Vector> = caps.iter().flat_map(|(_, c)| [c.segment.a, c.segment.b]).collect();
        for frame in [1, 3, 4, 5, 7, 8] {
            assert!(ends.iter().any(|e| (*e - f[frame].translation).length() < 1e-5), "frame {frame}");
        }
    }

    #[test]
    fn no_part_of_the_tool_reaches_past_the_tip_and_the_cup_stops_5_mm_short() {
        // Past the tip, the cup pushes into what it grasps, in physics too, and kicks it away
        // at the release.
        let tool: Vec<_> = panda_capsules().into_iter().filter(|c| c.link == TIP).collect();
        let reach = |c: &LinkCapsule| c.a.z.max(c.b.z) + c.radius;
        for c in &tool {
            assert!(reach(c) <= 1e-6, "{c:?} reaches {} m past the tip", reach(c));
        }
        let cup = tool.iter().min_by(|a, b| a.radius.total_cmp(&b.radius)).unwrap();
        assert!((reach(cup) + 0.005).abs() < 1e-6, "the cup ends {} m from the tip", reach(cup));
    }

    #[test]
    fn home_is_free_and_a_box_at_the_tool_is_not() {
        let checker = RobotChecker::new();
        let mut world = CollisionWorld::new();
        assert_eq!(checker.check(&HOME, &world, None), Ok(()));
        let tip = frames(&HOME)[TIP].translation;
        world.add(
            7,
            Pose::from_translation(tip - Vector::new(0.0, 0.0, -0.05)),
            SharedShape::cuboid(0.02, 0.02, 0.02),
        );
        assert!(matches!(checker.check(&HOME, &world, None), Err(Contact::Obstacle { obstacle: 7, .. })));
        world.remove(7);
        assert_eq!(checker.check(&HOME, &world, None), Ok(()));
    }

    #[test]
    fn a_tool_in_the_way_refuses_every_posture_that_reaches_its_tip_frame() {
        use rand::{RngExt, SeedableRng};
        // A slab at table height and a box held against the cup.
        let mut world = CollisionWorld::new();
        world.add(1, Pose::from_translation(Vector::new(0.5, 0.0, 0.1)), SharedShape::cuboid(0.3, 0.4, 0.02));
        let held = Attached {
            parts: vec![(
                Pose::from_translation(Vector::new(0.0, 0.0, 0.03)),
                SharedShape::cuboid(0.03, 0.03, 0.03),
            )],
        };
        let checker = RobotChecker::new().with_margin(0.0025);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut refused, mut clear) = (0, 0);
        for _ in 0..20_000 {
            let q: Joints = std::array::from_fn(|i| {
                rng.random_range(crate::panda::LIMITS.min[i]..crate::panda::LIMITS.max[i])
            });
            let tip = frames(&q)[TIP];
            for h in [None, Some(&held)] {
                if checker.tool_clear(&tip, &world, h) {
                    clear += 1;
                } else {
                    refused += 1;
                    assert!(checker.check(&q, &world, h).is_err(), "{q:?} passes with its tool in the way");
                }
            }
        }
        assert!(refused > 100 && clear > 100, "{refused} refused, {clear} clear");
    }

    #[test]
    fn folding_the_arm_onto_itself_is_a_self_collision() {
        let checker = RobotChecker::new();
        // Elbow folded fully and the wrist turned back toward the base.
        let q = [0.0, 1.2, 0.0, -3.0, 0.0, 3.7, 0.0];
        assert!(matches!(
            checker.check(&q, &CollisionWorld::new(), None),
            Err(Contact::SelfCollision { .. })
        ));
    }

    #[test]
    fn every_configuration_within_the_clearance_passes_the_check() {
        use rand::{RngExt, SeedableRng};
        let resolution = crate::panda::edge_resolution(0.005);
        let mut world = CollisionWorld::new();
        world.add(
            0,
            Pose::from_translation(Vector::new(0.5, 0.0, -0.05)),
            SharedShape::cuboid(0.4, 0.6, 0.05),
        );
        for (i, p) in [[0.45, 0.2, 0.1], [0.5, -0.25, 0.15], [0.3, 0.0, 0.6]].into_iter().enumerate() {
            world.add(
                i as u32 + 1,
                Pose::from_translation(Vector::from(p)),
                SharedShape::cuboid(0.05, 0.05, 0.1),
            );
        }
        let held = Attached {
            parts: vec![(
                Pose::from_translation(Vector::new(0.0, 0.0, 0.06)),
                SharedShape::cuboid(0.03, 0.04, 0.06),
            )],
        };
        let checker = RobotChecker::new().with_margin(0.0025);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let limits = crate::panda::LIMITS;
        let (mut tested, mut vouched) = (0, 0.0);
        while tested < 400 {
            let q: Joints = std::array::from_fn(|i| rng.random_range(limits.min[i]..limits.max[i]));
            let held = (tested % 2 == 0).then_some(&held);
            let Some(c) = checker.clearance(&q, &world, held, CLEARANCE_LIMIT) else { continue };
            assert!((0.0..=CLEARANCE_LIMIT).contains(&c));
            // A step in a random direction that moves no point by more than the clearance.
            let dir: Joints = std::array::from_fn(|_| rng.random_range(-1.0f32..1.0));
            let unit = resolution.sweep(&[0.0; DOF], &dir);
            let q2: Joints = std::array::from_fn(|i| q[i] + dir[i] * 0.999 * c / unit);
            if !limits.contains(&q2) {
                continue;
            }
            assert_eq!(checker.check(&q2, &world, held), Ok(()), "q {q:?} clearance {c}, q2 {q2:?}");
            tested += 1;
            vouched += c;
        }
        // Not a vacuous test: the clearances vouch for real motion.
        assert!(vouched / tested as f32 > 0.01, "mean clearance {}", vouched / tested as f32);
    }

    #[test]
    fn a_held_object_is_checked_too() {
        let checker = RobotChecker::new();
        let tip = frames(&HOME)[TIP];
        let mut world = CollisionWorld::new();
        // 20 cm below the tip: clear of the arm, but inside a held 30 cm stick.
        world.add(
            3,
            Pose::from_translation(tip.translation - Vector::new(0.0, 0.0, 0.2)),
            SharedShape::cuboid(0.02, 0.02, 0.02),
        );
        assert_eq!(checker.check(&HOME, &world, None), Ok(()));
        let held = Attached {
            parts: vec![(
                Pose::from_translation(Vector::new(0.0, 0.0, 0.15)),
                SharedShape::cuboid(0.01, 0.01, 0.15),
            )],
        };
        assert_eq!(checker.check(&HOME, &world, Some(&held)), Err(Contact::Held { obstacle: 3 }));
    }
}
