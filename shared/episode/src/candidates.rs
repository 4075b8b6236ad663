//! ReorientBot's candidate reorientation poses.
//!
//! Positions: a 10 x 8 grid over the reorientation area (x in [0.25, 0.75], y in [-0.55,
//! -0.25]). Orientations: Euler angles `(a, b, c)` (XYZ, intrinsic), each from 8 values in
//! [-pi, pi): 512 rotations of the canonical pose. The height puts the object's lowest point
//! 2 mm above the table top. A candidate is kept when its footprint (the xy bounding box) is
//! clear of every other pile object's, with 1 cm to spare.

use math::{Pose, Rotation, Vector};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use world::layout::{REORIENT_AREA, TABLE_TOP_Z};
use world::{Catalogue, ObjectModel, PlacedObject};

/// Grid points along x and y.
pub const GRID: (usize, usize) = (10, 8);
/// Values per Euler angle.
pub const ANGLES: usize = 8;

/// The 512 candidate rotations.
pub fn candidate_rotations() -> Vec<Rotation> {
    let step = std::f32::consts::TAU / ANGLES as f32;
    let angle = |k: usize| -std::f32::consts::PI + k as f32 * step;
    let mut out = Vec::with_capacity(ANGLES.pow(3));
    for a in 0..ANGLES {
        for b in 0..ANGLES {
            for c in 0..ANGLES {
                out.push(
                    Rotation::from_rotation_x(angle(a))
                        * Rotation::from_rotation_y(angle(b))
                        * Rotation::from_rotation_z(angle(c)),
                );
            }
        }
    }
    out
}

/// The grid positions (x, y).
pub fn grid_positions() -> Vec<[f32; 2]> {
    let [[x0, x1], [y0, y1]] = REORIENT_AREA;
    let mut out = Vec::with_capacity(GRID.0 * GRID.1);
    for i in 0..GRID.0 {
        for j in 0..GRID.1 {
            let x = x0 + (x1 - x0) * i as f32 / (GRID.0 - 1) as f32;
            let y = y0 + (y1 - y0) * j as f32 / (GRID.1 - 1) as f32;
            out.push([x, y]);
        }
    }
    out
}

/// The object at `(x, y)` with `rotation`, resting 2 mm above the table.
pub fn resting_pose(model: &ObjectModel, xy: [f32; 2], rotation: Rotation) -> Pose {
    let low = model.world_aabb(Pose::from_rotation(rotation)).mins.z;
    Pose::from_parts(Vector::new(xy[0], xy[1], TABLE_TOP_Z + 0.002 - low), rotation)
}

/// Every grid position x every rotation (positions outer), resting on the table: the 40,960
/// slots of the grid. The rest height depends on the rotation only, so it is found once per
/// rotation (512 bounding boxes, not 40,960).
pub fn table_grid(model: &ObjectModel) -> Vec<Pose> {
    let rests: Vec<Pose> =
        candidate_rotations().into_iter().map(|r| resting_pose(model, [0.0, 0.0], r)).collect();
    grid_positions()
        .into_iter()
        .flat_map(|[x, y]| {
            rests.iter().map(move |p| Pose::from_parts(p.translation + Vector::new(x, y, 0.0), p.rotation))
        })
        .collect()
}

/// Every candidate pose for pile object `target` whose footprint is clear of the other objects.
pub fn candidates(catalogue: &Catalogue, pile: &[PlacedObject], target: usize) -> Vec<Pose> {
    let others: Vec<Aabb> = pile
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != target)
        .map(|(_, o)| catalogue.model(o.class).world_aabb(o.pose))
        .collect();
    candidates_clear_of(catalogue.model(pile[target].class), &others)
}

/// Every candidate pose for `model` whose footprint is clear of the boxes `others`.
pub fn candidates_clear_of(model: &ObjectModel, others: &[Aabb]) -> Vec<Pose> {
    let others: Vec<Aabb> = others.iter().map(|o| o.loosened(0.01)).collect();
    table_grid(model)
        .into_iter()
        .filter(|pose| {
            let fp = model.world_aabb(*pose);
            others.iter().all(|o| {
                fp.maxs.x < o.mins.x || fp.mins.x > o.maxs.x || fp.maxs.y < o.mins.y || fp.mins.y > o.maxs.y
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::ObjectClass;

    #[test]
    fn table_grid_is_resting_pose_at_every_slot() {
        let cat = Catalogue::builtin();
        let m = cat.model(ObjectClass::SugarBox);
        let grid = table_grid(m);
        let rotations = candidate_rotations();
        assert_eq!(grid.len(), 40_960);
        for (i, xy) in grid_positions().into_iter().enumerate().step_by(7) {
            for (j, r) in rotations.iter().enumerate().step_by(29) {
                assert_eq!(grid[i * rotations.len() + j], resting_pose(m, xy, *r));
            }
        }
    }

    #[test]
    fn grid_has_40960_slots_and_rests_on_the_table() {
        assert_eq!(candidate_rotations().len() * grid_positions().len(), 40_960);
        let cat = Catalogue::builtin();
        let m = cat.model(ObjectClass::PowerDrill);
        for r in candidate_rotations().iter().step_by(37) {
            let p = resting_pose(m, [0.5, -0.4], *r);
            assert!((m.world_aabb(p).mins.z - (TABLE_TOP_Z + 0.002)).abs() < 1e-5);
        }
    }

    #[test]
    fn footprints_avoid_other_objects() {
        let cat = Catalogue::builtin();
        let pile = [
            PlacedObject {
                class: ObjectClass::SugarBox,
                pose: Pose::from_translation(Vector::new(0.5, 0.0, 0.1)),
            },
            // A wood block lying in the middle of the reorientation area.
            PlacedObject {
                class: ObjectClass::WoodBlock,
                pose: Pose::from_translation(Vector::new(0.5, -0.4, 0.125)),
            },
        ];
        let c = candidates(&cat, &pile, 0);
        assert!(!c.is_empty() && c.len() < 40_960);
        let block = cat.model(ObjectClass::WoodBlock).world_aabb(pile[1].pose);
        for p in &c {
            let fp = cat.model(ObjectClass::SugarBox).world_aabb(*p);
            assert!(
                fp.maxs.x < block.mins.x
                    || fp.mins.x > block.maxs.x
                    || fp.maxs.y < block.mins.y
                    || fp.mins.y > block.maxs.y
            );
        }
    }
}
