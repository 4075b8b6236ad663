//! The shelf: three stacked compartments open toward the robot, and placement targets in them.
//!
//! Shelf geometry (world frame): 0.60 m wide along x, 0.25 m deep along y (front opening at
//! y = 0.575, back at y = 0.825), centred at (0, 0.7), standing on the floor. Plates are 0.01 m
//! thick with centres at z = 0.015, 0.325, 0.635 and 0.935, so the compartments' clear interiors
//! are z in [0.02, 0.32], [0.33, 0.63] and [0.64, 0.93].
//!
//! A placement puts the object upright (canonical frame) on a compartment floor, yawed so that
//! its label faces the commanded direction (front 0, right +90 deg, left -90 deg, back 180 deg),
//! at the first spot of a grid search that keeps [`CLEARANCE`] from the shelf and from every
//! earlier placement and, for a task's target, that the arm can reach through the opening
//! ([`Shelf::reachable`]). Placed copies stay as obstacles, as in ReorientBot.

use std::fmt;
use std::str::FromStr;

use math::{Pose, Rotation, Vector};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::shape::SharedShape;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot::{CollisionWorld, HELD_CONTACT_TOLERANCE, IkSolver, RobotChecker, panda};
use serde::{Deserialize, Serialize};

use crate::catalogue::{Catalogue, ObjectClass, ObjectModel};
use crate::layout::StaticPart;
use crate::{PlacedObject, WorldError};

/// Shelf centre in the floor plane.
pub const SHELF_CENTER: [f32; 2] = [0.0, 0.7];
/// Compartment interior width (x), depth (y).
pub const SHELF_WIDTH: f32 = 0.60;
/// Compartment depth (y).
pub const SHELF_DEPTH: f32 = 0.25;
/// Plate thickness.
pub const PLATE: f32 = 0.01;
/// Plate centre heights, bottom to top.
pub const PLATE_Z: [f32; 4] = [0.015, 0.325, 0.635, 0.935];
/// Minimum gap kept between a placed object and the shelf or other objects, m.
pub const CLEARANCE: f32 = 0.01;
/// Grid step of the placement search, m.
pub const GRID_STEP: f32 = 0.01;
/// Rotations of the cup about its approach tried at a hold (it is free at grasp time).
pub const HOLD_YAWS: usize = 8;
/// Pre-place distance toward the robot (-y): the held object enters the compartment along this
/// lane, m.
pub const PRE_PLACE: f32 = 0.30;
/// The held object is inserted and released this far above its placement, m, so that it does
/// not scrape along the compartment floor on the way in (it then drops onto it).
pub const INSERT_CLEARANCE: f32 = 0.01;

/// A compartment of the shelf.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Lowest compartment.
    Bottom,
    /// Middle compartment.
    Middle,
    /// Highest compartment.
    Top,
}

impl Level {
    /// All levels, bottom to top.
    pub const ALL: [Level; 3] = [Level::Bottom, Level::Middle, Level::Top];

    /// The word a sentence and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            Level::Bottom => "bottom",
            Level::Middle => "middle",
            Level::Top => "top",
        }
    }

    /// World z of the compartment's floor surface.
    pub fn floor_z(self) -> f32 {
        PLATE_Z[self as usize] + 0.5 * PLATE
    }

    /// World z of the compartment's ceiling surface.
    pub fn ceiling_z(self) -> f32 {
        PLATE_Z[self as usize + 1] - 0.5 * PLATE
    }

    /// The compartment's clear interior.
    pub fn interior(self) -> Aabb {
        let (x, y) = (SHELF_CENTER[0], SHELF_CENTER[1]);
        Aabb::new(
            Vector::new(x - 0.5 * SHELF_WIDTH, y - 0.5 * SHELF_DEPTH, self.floor_z()),
            Vector::new(x + 0.5 * SHELF_WIDTH, y + 0.5 * SHELF_DEPTH, self.ceiling_z()),
        )
    }
}

/// The direction the object's label faces after placement, seen from the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Face {
    /// Label toward the robot (-y).
    Front,
    /// Label into the shelf (+y).
    Back,
    /// Label to the robot's left (-x).
    Left,
    /// Label to the robot's right (+x).
    Right,
}

impl Face {
    /// All facings.
    pub const ALL: [Face; 4] = [Face::Front, Face::Back, Face::Left, Face::Right];

    /// The word a sentence and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            Face::Front => "front",
            Face::Back => "back",
            Face::Left => "left",
            Face::Right => "right",
        }
    }

    /// Yaw about world z applied to the canonical upright pose, radians.
    pub fn yaw(self) -> f32 {
        use std::f32::consts::{FRAC_PI_2, PI};
        match self {
            Face::Front => 0.0,
            Face::Right => FRAC_PI_2,
            Face::Left => -FRAC_PI_2,
            Face::Back => PI,
        }
    }

    /// The world direction the label points to.
    pub fn direction(self) -> Vector {
        Rotation::from_rotation_z(self.yaw()) * crate::catalogue::FRONT
    }
}

macro_rules! named_enum_impls {
    ($t:ty, $what:literal) => {
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
        impl FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                <$t>::ALL.into_iter().find(|v| v.name() == s.trim().to_ascii_lowercase()).ok_or_else(|| {
                    let names: Vec<_> = <$t>::ALL.iter().map(|v| v.name()).collect();
                    format!("unknown {} {s:?}; expected one of {}", $what, names.join(", "))
                })
            }
        }
    };
}
named_enum_impls!(Level, "level");
named_enum_impls!(Face, "face");

/// The static plates of the shelf.
pub fn shelf_parts() -> Vec<StaticPart> {
    let (cx, cy) = (SHELF_CENTER[0], SHELF_CENTER[1]);
    let colour = [175, 165, 150];
    let height = PLATE_Z[3] + 0.5 * PLATE;
    let outer_w = SHELF_WIDTH + 2.0 * PLATE;
    let mut parts: Vec<StaticPart> = PLATE_Z
        .iter()
        .map(|&z| StaticPart {
            name: "shelf plate",
            shape: SharedShape::cuboid(0.5 * outer_w, 0.5 * SHELF_DEPTH, 0.5 * PLATE),
            pose: Pose::from_translation(Vector::new(cx, cy, z)),
            colour,
        })
        .collect();
    for side in [-1.0, 1.0] {
        parts.push(StaticPart {
            name: "shelf side",
            shape: SharedShape::cuboid(0.5 * PLATE, 0.5 * SHELF_DEPTH, 0.5 * height),
            pose: Pose::from_translation(Vector::new(
                cx + side * 0.5 * (SHELF_WIDTH + PLATE),
                cy,
                0.5 * height,
            )),
            colour,
        });
    }
    parts.push(StaticPart {
        name: "shelf back",
        shape: SharedShape::cuboid(0.5 * outer_w, 0.5 * PLATE, 0.5 * height),
        pose: Pose::from_translation(Vector::new(cx, cy + 0.5 * (SHELF_DEPTH + PLATE), 0.5 * height)),
        colour,
    });
    parts
}

/// The shelf with what has been placed on it so far.
#[derive(Clone)]
pub struct Shelf {
    plates: Vec<StaticPart>,
    /// Placed objects with their world-placed convex parts.
    placed: Vec<(PlacedObject, Vec<(Pose, SharedShape)>)>,
}

impl Default for Shelf {
    fn default() -> Self {
        Self::empty()
    }
}

impl Shelf {
    /// A shelf with nothing on it.
    pub fn empty() -> Self {
        Self { plates: shelf_parts(), placed: Vec::new() }
    }

    /// A shelf holding `objects` (their poses as given).
    pub fn with_objects(catalogue: &Catalogue, objects: &[PlacedObject]) -> Self {
        let mut shelf = Self::empty();
        for o in objects {
            shelf.add(catalogue, *o);
        }
        shelf
    }

    fn add(&mut self, catalogue: &Catalogue, object: PlacedObject) {
        let parts =
            catalogue.model(object.class).parts_at(object.pose).map(|(p, s)| (p, s.clone())).collect();
        self.placed.push((object, parts));
    }

    /// Objects on the shelf, in placement order.
    pub fn objects(&self) -> impl Iterator<Item = &PlacedObject> {
        self.placed.iter().map(|(o, _)| o)
    }

    /// The first collision-free, [reachable](Shelf::reachable) pose for `class` in `level`
    /// facing `face`, with a [clear lane](Shelf::lane_is_free) in, without placing it: where a
    /// task puts its target.
    pub fn find_placement(
        &self,
        catalogue: &Catalogue,
        class: ObjectClass,
        level: Level,
        face: Face,
    ) -> Result<Pose, WorldError> {
        self.first_spot(catalogue, class, level, face, true)
    }

    /// Stocks the shelf: `class` at the first collision-free pose in `level` facing `face`,
    /// left there as an obstacle. What already stands on a shelf was put there by someone
    /// else, so the arm's reach is not asked.
    pub fn place(
        &mut self,
        catalogue: &Catalogue,
        class: ObjectClass,
        level: Level,
        face: Face,
    ) -> Result<Pose, WorldError> {
        let pose = self.first_spot(catalogue, class, level, face, false)?;
        self.add(catalogue, PlacedObject { class, pose });
        Ok(pose)
    }

    /// The first collision-free pose (and, with `reachable_only`, reachable one).
    ///
    /// Search order: from the robot's left (-x) to its right, and at each x from the back of the
    /// compartment to the front, in [`GRID_STEP`] steps.
    fn first_spot(
        &self,
        catalogue: &Catalogue,
        class: ObjectClass,
        level: Level,
        face: Face,
        reachable_only: bool,
    ) -> Result<Pose, WorldError> {
        let model = catalogue.model(class);
        let rotation = Rotation::from_rotation_z(face.yaw());
        let z = level.floor_z() + model.rest_height() + 0.001;
        let interior = level.interior();
        let footprint = model.world_aabb(Pose::from_rotation(rotation));
        let margin_lo = -footprint.mins;
        let margin_hi = footprint.maxs;
        if z + margin_hi.z + CLEARANCE > interior.maxs.z {
            return Err(WorldError::NoPlacement { class, level, face });
        }
        let x_range = (interior.mins.x + margin_lo.x + CLEARANCE, interior.maxs.x - margin_hi.x - CLEARANCE);
        let y_range = (interior.mins.y + margin_lo.y + CLEARANCE, interior.maxs.y - margin_hi.y - CLEARANCE);
        let steps = |(lo, hi): (f32, f32)| if hi < lo { 0 } else { ((hi - lo) / GRID_STEP) as usize + 1 };
        let obstacles = reachable_only.then(|| self.obstacles());
        for ix in 0..steps(x_range) {
            for iy in 0..steps(y_range) {
                let p = Vector::new(x_range.0 + ix as f32 * GRID_STEP, y_range.1 - iy as f32 * GRID_STEP, z);
                let pose = Pose::from_parts(p, rotation);
                let reachable = || {
                    obstacles.as_ref().is_none_or(|o| {
                        self.lane_is_free(model, pose) && self.reachable_among(o, model, pose)
                    })
                };
                if self.is_free(model, pose) && reachable() {
                    return Ok(pose);
                }
            }
        }
        Err(WorldError::NoPlacement { class, level, face })
    }

    /// Whether the arm can put `model` down at `pose`: with the cup on the face toward the
    /// robot (at its centre or at one of the 8 points a quarter of its width and height off
    /// centre), approaching along +y as every place grasp that enters front-first roughly does,
    /// and at one of [`HOLD_YAWS`] rotations about the approach, the release
    /// [`INSERT_CLEARANCE`] above the spot is clear of the table, the shelf and everything on
    /// it, the held object included (as the executor checks a hold), and the pre-place pose
    /// [`PRE_PLACE`] in front of it has an IK solution too. The far corners of a compartment
    /// fail this (`cargo run --release -p episode --example shelf_reach` maps where the arm
    /// places), and a placement there would make the task impossible whatever the planner. IK
    /// restarts draw from a fixed seed (0), so the answer is a function of the arguments.
    pub fn reachable(&self, model: &ObjectModel, pose: Pose) -> bool {
        self.reachable_among(&self.obstacles(), model, pose)
    }

    /// Table, floor, plates and everything placed, as the arm's obstacles.
    fn obstacles(&self) -> CollisionWorld {
        let mut obstacles = CollisionWorld::new();
        let fixed = crate::layout::table_and_floor().into_iter().chain(self.plates.iter().cloned());
        for part in fixed {
            obstacles.add(0, part.pose, part.shape);
        }
        for (i, (_, parts)) in self.placed.iter().enumerate() {
            for (p, shape) in parts {
                obstacles.add(1 + i as u32, *p, shape.clone());
            }
        }
        obstacles
    }

    /// [`Shelf::reachable`] with the shelf's [obstacles](Shelf::obstacles) built once.
    fn reachable_among(&self, obstacles: &CollisionWorld, model: &ObjectModel, pose: Pose) -> bool {
        let aabb = model.world_aabb(pose);
        let (centre, half) = (aabb.center(), aabb.half_extents());
        let ik = IkSolver::default().restarts(4);
        let checker = RobotChecker::new().with_held_tolerance(HELD_CONTACT_TOLERANCE);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let toward_shelf = Rotation::from_rotation_arc(Vector::Z, Vector::Y);
        let offsets = [0.0, -0.5, 0.5];
        offsets.iter().flat_map(|&u| offsets.iter().map(move |&v| (u, v))).any(|(u, v)| {
            let release =
                Vector::new(centre.x + u * half.x, aabb.mins.y, centre.z + v * half.z + INSERT_CLEARANCE);
            (0..HOLD_YAWS).any(|k| {
                let yaw = Rotation::from_rotation_z(k as f32 * std::f32::consts::TAU / HOLD_YAWS as f32);
                let tip = Pose::from_parts(release, toward_shelf * yaw);
                let Ok(q) = ik.solve_pose(&tip, &panda::HOME, &mut rng) else { return false };
                if checker.check(&q, obstacles, Some(&model.held_at(&pose, &tip))).is_err() {
                    return false;
                }
                let pre = Pose::from_parts(release - Vector::Y * PRE_PLACE, tip.rotation);
                ik.solve_pose(&pre, &q, &mut rng).is_ok()
            })
        })
    }

    /// Whether the insertion lane to `pose` is clear of everything on the shelf: the object,
    /// [`INSERT_CLEARANCE`] up, at every [`GRID_STEP`] of the [`PRE_PLACE`] run in along +y. A
    /// spot at the back of a compartment behind an object standing at its front is free, yet
    /// the held object would meet that object on the way in.
    pub fn lane_is_free(&self, model: &ObjectModel, pose: Pose) -> bool {
        let steps = (PRE_PLACE / GRID_STEP).ceil() as usize;
        (1..=steps).all(|k| {
            let back = Vector::new(0.0, -(k as f32) * GRID_STEP, INSERT_CLEARANCE);
            let at = Pose::from_parts(pose.translation + back, pose.rotation);
            clear_of(model, at, self.placed_parts(f32::MIN_POSITIVE))
        })
    }

    /// Every part of what stands on the shelf, with the gap `model` must keep from it.
    fn placed_parts(&self, gap: f32) -> impl Iterator<Item = (&SharedShape, &Pose, f32)> {
        self.placed.iter().flat_map(move |(_, parts)| parts.iter().map(move |(p, s)| (s, p, gap)))
    }

    /// Whether `model` at `pose` is clear of the shelf's plates (it may rest 1 mm above a floor)
    /// and keeps [`CLEARANCE`] from everything already on the shelf. The side and back walls'
    /// clearance comes from the search range.
    pub fn is_free(&self, model: &ObjectModel, pose: Pose) -> bool {
        let plates = self.plates.iter().map(|p| (&p.shape, &p.pose, 0.0005));
        clear_of(model, pose, plates.chain(self.placed_parts(CLEARANCE)))
    }
}

/// Whether `model` at `pose` keeps each shape's gap from it (`d >= gap`). An unsupported shape
/// pair counts as a collision: never accept what was not checked.
fn clear_of<'a>(
    model: &ObjectModel,
    pose: Pose,
    others: impl Iterator<Item = (&'a SharedShape, &'a Pose, f32)>,
) -> bool {
    let aabb = model.world_aabb(pose);
    others.into_iter().all(|(other, other_pose, gap)| {
        !aabb.loosened(gap).intersects(&other.compute_aabb(other_pose))
            || model.distance_to(pose, other.as_ref(), other_pose).is_some_and(|d| d >= gap)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_directions_seen_from_the_robot() {
        // The robot looks along +y at the shelf: its right is +x.
        let cases = [
            (Face::Front, [0.0, -1.0]),
            (Face::Back, [0.0, 1.0]),
            (Face::Right, [1.0, 0.0]),
            (Face::Left, [-1.0, 0.0]),
        ];
        for (face, [x, y]) in cases {
            let d = face.direction();
            assert!((d - Vector::new(x, y, 0.0)).length() < 1e-6, "{face}: {d:?}");
        }
    }

    #[test]
    fn levels_and_faces_parse() {
        assert_eq!("Middle".parse::<Level>().unwrap(), Level::Middle);
        assert!("attic".parse::<Level>().unwrap_err().contains("bottom, middle, top"));
        assert_eq!("right".parse::<Face>().unwrap(), Face::Right);
        assert!("up".parse::<Face>().is_err());
    }

    #[test]
    fn compartments_are_thirty_centimetres() {
        for level in Level::ALL {
            let h = level.ceiling_z() - level.floor_z();
            assert!((h - 0.30).abs() < 0.011, "{level}: {h}");
        }
    }
}
