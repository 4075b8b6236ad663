//! What the robot knows when it plans: a [`Belief`] made from its observations.
//!
//! In the [`Regime::Belief`] (the default) the belief comes from perception alone: the target
//! class and its estimated pose, the pick grasps sampled on the predicted mask, the placement
//! read off the shelf map, and the rest of the table as column boxes built from the observed
//! depth ([`observed_obstacles`]). The shelf map and the object models are known, as in the
//! paper. After a release the robot looks again ([`reobserve`]) and estimates where the object
//! came to rest; nothing of the simulator's state reaches it.
//!
//! [`Regime::Oracle`] builds the belief from the scene's truth (`simworld::oracle_belief`, on
//! the world side, which alone holds the scene): the true mask, pose and pile. It is the upper
//! bound the belief regime is measured against, named as such wherever it is reported.

use grasp::Grasp;
use math::{Pose, Rotation, Vector};
use parry3d::bounding_volume::Aabb;
use parry3d::shape::SharedShape;
use robot::CollisionWorld;
use vision::CameraModel;
use world::layout::{TABLE_TOP_Z, TABLE_X, TABLE_Y, environment};
use world::{Catalogue, ObjectClass, ObjectModel, PlacedObject, RgbdFrame};

use crate::scene_world::{ENVIRONMENT, PILE_BASE, SHELF_BASE};

/// Where the robot's knowledge of the scene comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Regime {
    /// Perception only: what a real robot has.
    #[default]
    Belief,
    /// The simulator's truth: mask, poses and pile (an upper bound, not a robot).
    Oracle,
}

impl Regime {
    /// Both, the default first.
    pub const ALL: [Regime; 2] = [Regime::Belief, Regime::Oracle];

    /// `belief` or `oracle`.
    pub fn name(self) -> &'static str {
        match self {
            Regime::Belief => "belief",
            Regime::Oracle => "oracle",
        }
    }
}

impl std::str::FromStr for Regime {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Regime::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| format!("unknown regime {s:?}; regimes: belief, oracle"))
    }
}

impl std::fmt::Display for Regime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Something on the table the arm must avoid: convex parts and their bounding box.
#[derive(Clone)]
pub struct Obstacle {
    /// World poses and shapes.
    pub parts: Vec<(Pose, SharedShape)>,
    /// Their bounding box.
    pub aabb: Aabb,
}

impl Obstacle {
    /// An object model at `pose`.
    pub fn object(model: &ObjectModel, pose: Pose) -> Self {
        Obstacle {
            parts: model.parts_at(pose).map(|(p, s)| (p, s.clone())).collect(),
            aabb: model.world_aabb(pose),
        }
    }

    /// A box standing on the table top under `[x0, x1] x [y0, y1]`, up to `top`.
    pub fn column(x: [f32; 2], y: [f32; 2], top: f32) -> Self {
        let half = Vector::new(0.5 * (x[1] - x[0]), 0.5 * (y[1] - y[0]), 0.5 * (top - TABLE_TOP_Z));
        let center = Vector::new(0.5 * (x[0] + x[1]), 0.5 * (y[0] + y[1]), 0.5 * (top + TABLE_TOP_Z));
        let aabb = Aabb::new(center - half, center + half);
        Obstacle {
            parts: vec![(Pose::from_translation(center), SharedShape::cuboid(half.x, half.y, half.z))],
            aabb,
        }
    }
}

/// What the robot believes of the scene when it plans a task.
#[derive(Clone)]
pub struct Belief {
    /// The sentence of the task.
    pub prompt: String,
    /// The object the sentence asks for, as perceived.
    pub class: ObjectClass,
    /// Its estimated pose where it lies.
    pub object: Pose,
    /// Pick grasps on what was seen of it, in its object frame (they move with it).
    pub picks: Vec<Grasp>,
    /// Place grasps on its model at the placement, in the object frame.
    pub places: Vec<Grasp>,
    /// Where the sentence asks it to go, from the shelf map.
    pub placement: Pose,
    /// Everything else on the table, as seen.
    pub obstacles: Vec<Obstacle>,
    /// The shelf's objects (the shelf map is known).
    pub shelf: Vec<PlacedObject>,
}

impl Belief {
    /// The target's model.
    pub fn model<'a>(&self, catalogue: &'a Catalogue) -> &'a ObjectModel {
        catalogue.model(self.class)
    }

    /// Obstacles for motion planning with the target at `object`, and the same without it
    /// (the target's id is [`PILE_BASE`], the obstacles' follow it).
    pub fn worlds(&self, catalogue: &Catalogue, object: &Pose) -> (CollisionWorld, CollisionWorld) {
        let mut without = CollisionWorld::new();
        for p in environment() {
            without.add(ENVIRONMENT, p.pose, p.shape);
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            for (pose, shape) in &o.parts {
                without.add(PILE_BASE + 1 + i as u32, *pose, shape.clone());
            }
        }
        for (j, o) in self.shelf.iter().enumerate() {
            for (pose, shape) in catalogue.model(o.class).parts_at(o.pose) {
                without.add(SHELF_BASE + j as u32, pose, shape.clone());
            }
        }
        let mut world = without.clone();
        for (pose, shape) in self.model(catalogue).parts_at(*object) {
            world.add(PILE_BASE, pose, shape.clone());
        }
        (world, without)
    }
}

/// The objects of `pile` other than `target`, as obstacles.
pub fn others(catalogue: &Catalogue, pile: &[PlacedObject], target: usize) -> Vec<Obstacle> {
    (pile.iter().enumerate())
        .filter(|&(i, _)| i != target)
        .map(|(_, o)| Obstacle::object(catalogue.model(o.class), o.pose))
        .collect()
}

/// Edge of an observed column, m: fine enough to leave the gaps between objects open.
pub const COLUMN_CELL: f32 = 0.01;
/// A point this close above the table top is the table, m.
const TABLE_CLEARANCE: f32 = 0.006;
/// A point this close to the known environment (bin walls, shelf) is the environment, m.
const ENVIRONMENT_CLEARANCE: f32 = 0.006;
/// Neighbouring cells whose tops differ by less than this are merged into one box, m.
const MERGE_TOLERANCE: f32 = 0.015;
/// Every how many pixels along a row and a column a point is taken: a 1 cm cell is seen by
/// several pixels at any stride up to this one.
const PIXEL_STRIDE: usize = 2;

/// The table's contents seen in `frame` as column boxes on a [`COLUMN_CELL`] grid, each from
/// the table top up to the highest point observed over its cell: what the camera cannot see
/// under an overhang is taken to be solid. Points on the table top, on the known environment
/// (the bin, the shelf and `shelf`'s objects) and those `ignore` claims (the target, which is
/// planned with its model instead) do not count. Neighbouring cells of a grid row with
/// similar tops share one box.
pub fn observed_obstacles(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    shelf: &[PlacedObject],
    ignore: impl Fn(usize, Vector) -> bool,
) -> Vec<Obstacle> {
    let known: Vec<(Pose, SharedShape)> = environment()
        .into_iter()
        .filter(|p| p.name != "table")
        .map(|p| (p.pose, p.shape))
        .chain(
            shelf.iter().flat_map(|o| catalogue.model(o.class).parts_at(o.pose).map(|(p, s)| (p, s.clone()))),
        )
        .collect();
    let camera: &CameraModel = &frame.camera;
    let (width, height) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
    let cols = ((TABLE_Y[1] - TABLE_Y[0]) / COLUMN_CELL).ceil() as usize;
    let rows = ((TABLE_X[1] - TABLE_X[0]) / COLUMN_CELL).ceil() as usize;
    let mut top = vec![f32::NEG_INFINITY; rows * cols];
    for v in (0..height).step_by(PIXEL_STRIDE) {
        for u in (0..width).step_by(PIXEL_STRIDE) {
            let pixel = v * width + u;
            let d = frame.depth.get(pixel).copied().unwrap_or(0.0);
            if !(d > 0.0 && d.is_finite()) {
                continue;
            }
            let p = camera.unproject(u as u32, v as u32, d);
            if p.z < TABLE_TOP_Z + TABLE_CLEARANCE || ignore(pixel, p) {
                continue;
            }
            let (r, c) = ((p.x - TABLE_X[0]) / COLUMN_CELL, (p.y - TABLE_Y[0]) / COLUMN_CELL);
            if r < 0.0 || c < 0.0 || r as usize >= rows || c as usize >= cols {
                continue;
            }
            let near_known = known
                .iter()
                .any(|(pose, shape)| shape.distance_to_point(pose, p, true) < ENVIRONMENT_CLEARANCE);
            if near_known {
                continue;
            }
            let cell = &mut top[r as usize * cols + c as usize];
            *cell = cell.max(p.z);
        }
    }
    let mut out = Vec::new();
    for r in 0..rows {
        let x = [TABLE_X[0] + r as f32 * COLUMN_CELL, TABLE_X[0] + (r + 1) as f32 * COLUMN_CELL];
        let mut c = 0;
        while c < cols {
            let h = top[r * cols + c];
            if h == f32::NEG_INFINITY {
                c += 1;
                continue;
            }
            let (start, mut high, mut low) = (c, h, h);
            c += 1;
            while c < cols {
                let next = top[r * cols + c];
                if next == f32::NEG_INFINITY || next.max(high) - next.min(low) > MERGE_TOLERANCE {
                    break;
                }
                (high, low) = (high.max(next), low.min(next));
                c += 1;
            }
            let y = [TABLE_Y[0] + start as f32 * COLUMN_CELL, TABLE_Y[0] + c as f32 * COLUMN_CELL];
            out.push(Obstacle::column(x, y, high));
        }
    }
    out
}

/// What the robot knows is there besides the table top: the bin, the shelf and its objects.
fn known_parts(catalogue: &Catalogue, shelf: &[PlacedObject]) -> Vec<(Pose, SharedShape)> {
    environment()
        .into_iter()
        .filter(|p| p.name != "table")
        .map(|p| (p.pose, p.shape))
        .chain(
            shelf.iter().flat_map(|o| catalogue.model(o.class).parts_at(o.pose).map(|(p, s)| (p, s.clone()))),
        )
        .collect()
}

/// Whether `p` lies on the known environment ([`ENVIRONMENT_CLEARANCE`]).
fn near_known(known: &[(Pose, SharedShape)], p: Vector) -> bool {
    known.iter().any(|(pose, shape)| shape.distance_to_point(pose, p, true) < ENVIRONMENT_CLEARANCE)
}

/// Whether world point `p` lies on or within `margin` of `model` at `pose`.
pub fn explained_by(model: &ObjectModel, pose: &Pose, p: Vector, margin: f32) -> bool {
    model.parts_at(*pose).any(|(part, shape)| shape.distance_to_point(&part, p, true) < margin)
}

/// Points within this distance of the estimated target model are the target's, m.
pub const TARGET_MARGIN: f32 = 0.01;

/// The observed obstacles of `frame` other than the target: the pixels of `mask` and the
/// points its model at `pose` explains are the target's.
pub fn obstacles_around(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    shelf: &[PlacedObject],
    model: &ObjectModel,
    pose: &Pose,
    mask: &[bool],
) -> Vec<Obstacle> {
    observed_obstacles(catalogue, frame, shelf, |pixel, p| {
        mask.get(pixel).copied().unwrap_or(false) || explained_by(model, pose, p, TARGET_MARGIN)
    })
}

/// How far from where the robot expects the object a point may lie and still be taken for it
/// when looking again after a release, m.
pub const REOBSERVE_RADIUS: f32 = 0.15;

/// A connected region of fewer pixels than this is the sensor's speckle, not an object: a
/// table pixel whose depth noise lifts it over [`TABLE_CLEARANCE`], a flying pixel at an edge.
/// The smallest target seen end-on covers ~300 pixels of the pile camera, and the camera over
/// the release is nearer.
pub const MIN_RELEASED_REGION_PIXELS: usize = 30;

/// The pixels of `frame` that are the released object: above the table, not on the known
/// environment (the bin's wall stands next to the reorientation area) and not inside
/// `obstacles` seen before; of those, the connected region nearest `expected` among the
/// regions of at least [`MIN_RELEASED_REGION_PIXELS`] (the nearest region of any size when none
/// is that large) that reach within [`REOBSERVE_RADIUS`] of it (in the table's plane), all of
/// the region: an object that tumbled may lie across that circle. The reorientation area is
/// kept clear of the pile, so what lies there is the object.
pub fn released_object_mask(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    shelf: &[PlacedObject],
    expected: Vector,
    obstacles: &[Obstacle],
) -> Vec<bool> {
    let known = known_parts(catalogue, shelf);
    let camera = &frame.camera;
    let width = camera.intrinsics.width as usize;
    // Squared distance in the table's plane from `expected`, for the pixels that may be the
    // object.
    let candidates: Vec<Option<f32>> = (frame.depth.iter().enumerate())
        .map(|(pixel, &d)| {
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let p = camera.unproject((pixel % width) as u32, (pixel / width) as u32, d);
            let dx = p.x - expected.x;
            let dy = p.y - expected.y;
            let keep = p.z > TABLE_TOP_Z + TABLE_CLEARANCE
                && !near_known(&known, p)
                && !obstacles.iter().any(|o| {
                    let a = o.aabb;
                    p.x > a.mins.x - 0.005
                        && p.x < a.maxs.x + 0.005
                        && p.y > a.mins.y - 0.005
                        && p.y < a.maxs.y + 0.005
                        && p.z < a.maxs.z + 0.005
                });
            keep.then_some(dx * dx + dy * dy)
        })
        .collect();
    // The connected regions (8-neighbours), each with its pixels and its distance from
    // `expected`; another object nearby is another region.
    let height = candidates.len() / width.max(1);
    let mut region_of = vec![usize::MAX; candidates.len()];
    let mut regions: Vec<(Vec<usize>, f32)> = Vec::new();
    for start in 0..candidates.len() {
        if candidates[start].is_none() || region_of[start] != usize::MAX {
            continue;
        }
        let id = regions.len();
        let (mut pixels, mut nearest) = (Vec::new(), f32::INFINITY);
        let mut todo = vec![start];
        region_of[start] = id;
        while let Some(i) = todo.pop() {
            pixels.push(i);
            nearest = nearest.min(candidates[i].unwrap_or(f32::INFINITY));
            let (u, v) = ((i % width) as i64, (i / width) as i64);
            for (du, dv) in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, 1), (-1, 1), (1, -1)] {
                let (x, y) = (u + du, v + dv);
                if x < 0 || y < 0 || x >= width as i64 || y >= height as i64 {
                    continue;
                }
                let j = y as usize * width + x as usize;
                if candidates[j].is_some() && region_of[j] == usize::MAX {
                    region_of[j] = id;
                    todo.push(j);
                }
            }
        }
        regions.push((pixels, nearest));
    }
    // A region is the object's when it reaches within the radius; the object may lie across
    // it, and the rest of it is the object too (a fit to the part within would shrink it).
    let nearest_of = |large: bool| {
        regions
            .iter()
            .filter(|(_, nearest)| *nearest < REOBSERVE_RADIUS * REOBSERVE_RADIUS)
            .filter(|(pixels, _)| !large || pixels.len() >= MIN_RELEASED_REGION_PIXELS)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let mut mask = vec![false; candidates.len()];
    if let Some((pixels, _)) = nearest_of(true).or_else(|| nearest_of(false)) {
        for &i in pixels {
            mask[i] = true;
        }
    }
    mask
}

/// The pixels of `mask` within [`REOBSERVE_RADIUS`] (in the table's plane) of `expected`.
fn within_reach(frame: &RgbdFrame, mask: &[bool], expected: Vector) -> Vec<bool> {
    let camera = &frame.camera;
    let width = camera.intrinsics.width as usize;
    (mask.iter().zip(&frame.depth).enumerate())
        .map(|(pixel, (&m, &d))| {
            m && {
                let p = camera.unproject((pixel % width) as u32, (pixel / width) as u32, d);
                (p.x - expected.x).powi(2) + (p.y - expected.y).powi(2) < REOBSERVE_RADIUS * REOBSERVE_RADIUS
            }
        })
        .collect()
}

/// What a second look at the released object gave: its estimated pose and mask.
#[derive(Clone, Debug)]
pub struct Reobserved {
    /// The estimated pose.
    pub pose: Pose,
    /// The pixels taken for the object.
    pub mask: Vec<bool>,
}

/// Pose estimation on a second look, behind a trait so the episode needs no estimator of its
/// own choosing (the `pose` crate's, in practice).
pub trait Reobserver {
    /// The pose of `model` in `frame` under `mask`, or why there is none; where the frame
    /// cannot tell symmetric poses apart, the one nearest `prior` (what the robot expects).
    fn estimate(
        &mut self,
        model: &ObjectModel,
        frame: &RgbdFrame,
        mask: &[bool],
        prior: Rotation,
    ) -> Result<Pose, String>;
}

/// Where the released object lies, from a second look at `frame`: the mask of what lies near
/// `expected` ([`released_object_mask`]) and the pose `reobserver` fits to it, the symmetric
/// variant nearest the orientation `prior` where the frame cannot tell.
pub fn reobserve(
    reobserver: &mut dyn Reobserver,
    catalogue: &Catalogue,
    belief: &Belief,
    frame: &RgbdFrame,
    expected: Vector,
    prior: Rotation,
) -> Result<Reobserved, String> {
    let model = belief.model(catalogue);
    let mask = released_object_mask(catalogue, frame, &belief.shelf, expected, &belief.obstacles);
    if !mask.iter().any(|&m| m) {
        return Err("nothing seen where the object was released".into());
    }
    let pose = match reobserver.estimate(model, frame, &mask, prior) {
        Ok(pose) => pose,
        Err(reason) => {
            // The region may run on into something the object came to rest against: its part
            // within reach of where it was expected is then the object alone.
            let core = within_reach(frame, &mask, expected);
            if core == mask || !core.iter().any(|&m| m) {
                return Err(reason);
            }
            let pose = reobserver.estimate(model, frame, &core, prior)?;
            return Ok(Reobserved { pose, mask: core });
        }
    };
    Ok(Reobserved { pose, mask })
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::mask_of_segment;
    use scene::Scene;
    use world::render::segment_of_pile_object;

    #[test]
    fn regimes_parse_by_name_and_unknown_ones_are_named() {
        assert_eq!("oracle".parse::<Regime>(), Ok(Regime::Oracle));
        assert_eq!("belief".parse::<Regime>(), Ok(Regime::Belief));
        assert!("truth".parse::<Regime>().unwrap_err().contains("\"truth\""));
        assert_eq!(Regime::default(), Regime::Belief);
    }

    #[test]
    fn a_speckle_nearer_than_the_released_object_is_not_taken_for_it() {
        let catalogue = Catalogue::builtin();
        // The test is the world: it knows where the object is and renders the frame; the
        // function under test gets the frame as the robot does, without its segmentation.
        let scene = Scene::generate(&catalogue, 3).unwrap();
        let frame = scene.camera_frame(&catalogue).without_segmentation();
        let camera = &frame.camera;
        let width = camera.intrinsics.width as usize;
        let target = scene.objects[scene.tasks[0].target_index].pose.translation;
        // Expected beside the object, over bare table, where one pixel's noise lifts it 2 cm.
        let on_table = |pixel: usize| {
            let d = frame.depth[pixel];
            camera.unproject((pixel % width) as u32, (pixel / width) as u32, d).z < TABLE_TOP_Z + 0.003
        };
        let (expected, pixel, depth) = [(0.07, 0.0), (-0.07, 0.0), (0.0, 0.07), (0.0, -0.07)]
            .into_iter()
            .find_map(|(dx, dy)| {
                let expected = target + Vector::new(dx, dy, 0.0);
                let (u, v, z) =
                    camera.project_world(Vector::new(expected.x, expected.y, TABLE_TOP_Z + 0.02))?;
                let pixel = v as usize * width + u as usize;
                on_table(pixel).then_some((expected, pixel, z))
            })
            .expect("bare table beside the target");
        let clean = released_object_mask(&catalogue, &frame, &scene.shelf_objects, expected, &[]);
        assert!(clean.iter().filter(|&&m| m).count() >= MIN_RELEASED_REGION_PIXELS);
        assert!(!clean[pixel]);
        let mut speckled = frame.clone();
        speckled.depth[pixel] = depth;
        let mask = released_object_mask(&catalogue, &speckled, &scene.shelf_objects, expected, &[]);
        assert_eq!(mask, clean, "the speckle under the expected position was taken for the object");
    }

    /// Scene 3's first frame as the robot gets it, the true pixels of its first task's target,
    /// the columns of everything else, and a point where the robot might expect the target:
    /// its nearest pixels within [`REOBSERVE_RADIUS`] of it, its farthest beyond.
    fn target_across_the_reach() -> (Catalogue, Scene, RgbdFrame, Vec<bool>, Vec<Obstacle>, Vector) {
        let catalogue = Catalogue::builtin();
        let scene = Scene::generate(&catalogue, 3).unwrap();
        let truth = scene.camera_frame(&catalogue);
        let target = scene.tasks[0].target_index;
        let pixels = mask_of_segment(&truth.segmentation, segment_of_pile_object(target));
        let model = catalogue.model(scene.objects[target].class);
        let pose = scene.objects[target].pose;
        let columns = obstacles_around(&catalogue, &truth, &scene.shelf_objects, model, &pose, &pixels);
        let expected = pose.translation + Vector::new(0.0, REOBSERVE_RADIUS - 0.02, 0.0);
        (catalogue, scene, truth.without_segmentation(), pixels, columns, expected)
    }

    /// The pixels of `mask` farther than [`REOBSERVE_RADIUS`] from `expected`, in the table's
    /// plane.
    fn beyond_reach(frame: &RgbdFrame, mask: &[bool], expected: Vector) -> usize {
        let core = within_reach(frame, mask, expected);
        mask.iter().zip(&core).filter(|&(&m, &c)| m && !c).count()
    }

    #[test]
    fn an_object_lying_across_the_reach_of_the_second_look_is_seen_whole() {
        // Invariant: the region that reaches within the radius is the object's in full; cut at
        // the radius, a fit to the part within shrinks the object into it.
        let (catalogue, scene, frame, target, columns, expected) = target_across_the_reach();
        let mask = released_object_mask(&catalogue, &frame, &scene.shelf_objects, expected, &columns);
        let (of_target, others) = mask.iter().zip(&target).fold((0, 0), |(t, o), (&m, &is_target)| match m {
            true if is_target => (t + 1, o),
            true => (t, o + 1),
            false => (t, o),
        });
        let seen = target.iter().filter(|&&t| t).count();
        assert!(of_target * 10 >= seen * 9, "the mask holds {of_target} of the target's {seen} pixels");
        assert!(others * 10 <= of_target, "{others} pixels of the mask are not the target's");
        let beyond = beyond_reach(&frame, &mask, expected);
        assert!(beyond * 10 >= of_target, "only {beyond} of the mask's pixels lie beyond the reach");
    }

    /// Fails its first estimate and fits the second, keeping the masks it was given.
    struct FailsFirst(Vec<Vec<bool>>);

    impl Reobserver for FailsFirst {
        fn estimate(
            &mut self,
            _: &ObjectModel,
            _: &RgbdFrame,
            mask: &[bool],
            prior: Rotation,
        ) -> Result<Pose, String> {
            self.0.push(mask.to_vec());
            if self.0.len() == 1 { Err("no fit".into()) } else { Ok(Pose::from_parts(Vector::ZERO, prior)) }
        }
    }

    #[test]
    fn a_region_no_pose_explains_is_fitted_again_within_the_reach() {
        let (catalogue, scene, frame, _, columns, expected) = target_across_the_reach();
        let belief = Belief {
            prompt: String::new(),
            class: scene.objects[scene.tasks[0].target_index].class,
            object: Pose::IDENTITY,
            picks: Vec::new(),
            places: Vec::new(),
            placement: Pose::IDENTITY,
            obstacles: columns,
            shelf: scene.shelf_objects.clone(),
        };
        let mut fits = FailsFirst(Vec::new());
        let seen = reobserve(&mut fits, &catalogue, &belief, &frame, expected, Rotation::IDENTITY).unwrap();
        let [region, core] = &fits.0[..] else { panic!("{} fits", fits.0.len()) };
        assert!(beyond_reach(&frame, region, expected) > 0);
        assert_eq!(beyond_reach(&frame, core, expected), 0);
        assert!(core.iter().any(|&m| m));
        assert_eq!(&seen.mask, core, "the mask kept is the one fitted");
    }

    #[test]
    fn observed_columns_cover_the_pile_and_leave_the_target_out() {
        let catalogue = Catalogue::builtin();
        let scene = Scene::generate(&catalogue, 3).unwrap();
        let frame = scene.camera_frame(&catalogue);
        let target = scene.tasks[0].target_index;
        let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(target));
        let model = catalogue.model(scene.objects[target].class);
        let columns = obstacles_around(
            &catalogue,
            &frame,
            &scene.shelf_objects,
            model,
            &scene.objects[target].pose,
            &mask,
        );
        assert!(!columns.is_empty());
        // Every visible pile object other than the target is under some column.
        for (i, o) in scene.objects.iter().enumerate() {
            let seen = frame.segmentation.iter().filter(|&&s| s == segment_of_pile_object(i)).count();
            if i == target || seen < 50 {
                continue;
            }
            let c = o.pose.translation;
            let covered = columns.iter().any(|col| {
                col.aabb.mins.x - 0.05 < c.x
                    && c.x < col.aabb.maxs.x + 0.05
                    && col.aabb.mins.y - 0.05 < c.y
                    && c.y < col.aabb.maxs.y + 0.05
            });
            assert!(covered, "pile object {i} at {c:?} has no column near it");
        }
        // Nothing stands where only the target is: its centre's cell is free unless a
        // neighbour reaches over it.
        let t = scene.objects[target].pose.translation;
        let over_target = columns.iter().filter(|col| {
            col.aabb.mins.x < t.x && t.x < col.aabb.maxs.x && col.aabb.mins.y < t.y && t.y < col.aabb.maxs.y
        });
        assert!(over_target.clone().all(|col| col.aabb.maxs.z < t.z + 0.2), "a column over the target");
    }
}
