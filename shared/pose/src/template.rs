//! The model side of the fit: points sampled on the object's outer surface with their normals, a
//! grid for neighbour queries, and the axis-aligned rotations that map the shape onto itself.

use std::f32::consts::TAU;

use math::{Matrix, Pose, Rotation, Vector};
use parry3d::shape::SharedShape;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use vision::CameraModel;
use world::ObjectModel;
use world::raycast::RayCaster;

use crate::colour::shows_label;
use crate::grid::{Grid, fast_floor};

/// Grid cell edges for model queries, m, and the samples in the coarse grid: a search finds
/// everything within one cell, which covers the refinement's radius (fine) or the quick fit's
/// wider one (coarse, over fewer samples so that a query still visits a few dozen).
const FINE_CELL: f32 = 0.01;
const COARSE_CELL: f32 = 0.02;
const COARSE_SAMPLES: usize = 600;
/// A sample counts as buried (inside another part, so not on the outer surface) this deep, m.
const BURIED: f32 = 5e-4;
/// A rotation is a symmetry when the rotated samples lie this close to the surface, m.
const SYMMETRY_TOL: f32 = 1.5e-3;

/// A piece of a part's surface, in the part's frame.
#[derive(Clone, Copy)]
enum Patch {
    /// `centre + u a + v b` for `u, v` in [-1, 1].
    Rect { centre: Vector, a: Vector, b: Vector, normal: Vector },
    /// A triangle of a convex polyhedron's face.
    Triangle { a: Vector, b: Vector, c: Vector, normal: Vector },
    /// Side of a cylinder along local y (parry's convention).
    CylinderSide { radius: f32, half_height: f32 },
    /// Cap of a cylinder along local y at `y`, outward normal `sign` y.
    Disc { radius: f32, y: f32, sign: f32 },
}

impl Patch {
    fn area(&self) -> f32 {
        match *self {
            Self::Rect { a, b, .. } => 4.0 * a.length() * b.length(),
            Self::Triangle { a, b, c, .. } => 0.5 * (b - a).cross(c - a).length(),
            Self::CylinderSide { radius, half_height } => TAU * radius * 2.0 * half_height,
            Self::Disc { radius, .. } => 0.5 * TAU * radius * radius,
        }
    }

    /// A uniformly distributed point on the patch and the outward normal there.
    fn sample(&self, rng: &mut ChaCha8Rng) -> (Vector, Vector) {
        let (s, t): (f32, f32) = (rng.random(), rng.random());
        match *self {
            Self::Rect { centre, a, b, normal } => {
                (centre + a * (2.0 * s - 1.0) + b * (2.0 * t - 1.0), normal)
            }
            Self::Triangle { a, b, c, normal } => {
                let (s, t) = if s + t > 1.0 { (1.0 - s, 1.0 - t) } else { (s, t) };
                (a + (b - a) * s + (c - a) * t, normal)
            }
            Self::CylinderSide { radius, half_height } => {
                let (c, sn) = ((TAU * s).cos(), (TAU * s).sin());
                (Vector::new(radius * c, half_height * (2.0 * t - 1.0), radius * sn), Vector::new(c, 0.0, sn))
            }
            Self::Disc { radius, y, sign } => {
                let r = radius * s.sqrt();
                let (c, sn) = ((TAU * t).cos(), (TAU * t).sin());
                (Vector::new(r * c, y, r * sn), Vector::new(0.0, sign, 0.0))
            }
        }
    }
}

fn box_patches(centre: Vector, half: Vector, out: &mut Vec<Patch>) {
    let axes = [Vector::X, Vector::Y, Vector::Z];
    let h = half.to_array();
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        for sign in [1.0, -1.0] {
            out.push(Patch::Rect {
                centre: centre + axes[k] * (sign * h[k]),
                a: axes[i] * h[i],
                b: axes[j] * h[j],
                normal: axes[k] * sign,
            });
        }
    }
}

fn shape_patches(shape: &SharedShape) -> Vec<Patch> {
    let mut out = Vec::new();
    if let Some(c) = shape.as_cuboid() {
        box_patches(Vector::ZERO, c.half_extents, &mut out);
    } else if let Some(c) = shape.as_cylinder() {
        out.push(Patch::CylinderSide { radius: c.radius, half_height: c.half_height });
        for sign in [1.0, -1.0] {
            out.push(Patch::Disc { radius: c.radius, y: sign * c.half_height, sign });
        }
    } else if let Some(p) = shape.as_convex_polyhedron() {
        let (points, adj) = (p.points(), p.vertices_adj_to_face());
        for face in p.faces() {
            let first = face.first_vertex_or_edge as usize;
            let ring = &adj[first..first + face.num_vertices_or_edges as usize];
            // Faces are convex polygons with their vertices in order: a fan covers them.
            for w in ring.windows(2).skip(1) {
                let (a, b, c) = (points[ring[0] as usize], points[w[0] as usize], points[w[1] as usize]);
                out.push(Patch::Triangle { a, b, c, normal: face.normal });
            }
        }
    } else {
        // Shapes the catalogue does not use: their bounding box stands in for the surface.
        let aabb = shape.compute_local_aabb();
        box_patches(aabb.center(), aabb.half_extents(), &mut out);
    }
    out
}

/// Whether a part-frame point lies deeper than `depth` inside the part.
fn buried(caster: &RayCaster, shape: &SharedShape, p: Vector, depth: f32) -> bool {
    match caster {
        RayCaster::Polytope(planes) => planes.iter().all(|&(n, d)| n.dot(p) < d - depth),
        RayCaster::Cylinder { half_height, radius } => {
            p.y.abs() < half_height - depth && p.x * p.x + p.z * p.z < (radius - depth).powi(2)
        }
        RayCaster::Parry(_) => shape.contains_local_point(p),
    }
}

/// The 24 rotations that map the coordinate axes onto (signed) coordinate axes.
pub(crate) fn axis_rotations() -> Vec<Rotation> {
    let axes = [Vector::X, Vector::Y, Vector::Z];
    let mut out = Vec::with_capacity(24);
    for perm in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
        for signs in 0..8u32 {
            let s = |k: u32| if signs >> k & 1 == 1 { -1.0 } else { 1.0 };
            let m = Matrix::from_cols(axes[perm[0]] * s(0), axes[perm[1]] * s(1), axes[perm[2]] * s(2));
            if m.determinant() > 0.0 {
                out.push(Rotation::from_mat3(&m).normalize());
            }
        }
    }
    out
}

/// A surface sample: position and outward unit normal, object frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Surfel {
    pub(crate) p: Vector,
    pub(crate) n: Vector,
    /// Whether the renderer draws it in the label colour.
    pub(crate) label: bool,
}

/// Surface samples in a grid's cell order, for nearest-neighbour queries.
#[derive(Clone, Debug)]
pub(crate) struct SurfelGrid {
    pub(crate) grid: Grid,
    pub(crate) surfels: Vec<Surfel>,
    /// Mean spacing of these samples, m: `sqrt(area / samples)`.
    pub(crate) spacing: f32,
}

impl SurfelGrid {
    fn new(points: &[Vector], normals: &[Vector], labels: &[bool], cell: f32, area: f32) -> Self {
        let (grid, order) = Grid::new(points, cell);
        let surfels = order
            .iter()
            .map(|&k| Surfel { p: points[k as usize], n: normals[k as usize], label: labels[k as usize] })
            .collect();
        Self { grid, surfels, spacing: (area / points.len().max(1) as f32).sqrt() }
    }

    /// Whether an object-frame point with outward normal `normal` lies within `tol` of the
    /// sampled surface (point-to-plane to a nearby sample with a similar normal).
    fn near_surface(&self, p: Vector, normal: Vector, tol: f32) -> bool {
        let mut found = false;
        self.grid.for_each_near(p, |range| {
            // Twice the mean spacing: a random surface point almost surely has a sample that
            // near (on a plane the chance of none is exp(-4 pi)).
            let reach = 2.0 * self.spacing + tol;
            found |= self.surfels[range].iter().any(|s| {
                s.n.dot(normal) > 0.9
                    && (p - s.p).length_squared() < reach * reach
                    && (p - s.p).dot(s.n).abs() < tol
            });
        });
        found
    }
}

/// A catalogue object prepared for fitting: surface samples in the object frame, a neighbour
/// grid over them, and its geometric symmetries.
///
/// Build one per object model and reuse it across frames with
/// [`crate::Estimator::estimate_with`]; [`crate::Estimator::estimate`] builds it every call.
#[derive(Clone)]
pub struct ModelTemplate {
    pub(crate) model: ObjectModel,
    /// Samples on the outer surface, object frame, in random order (so any prefix is a uniform
    /// subsample).
    pub(crate) points: Vec<Vector>,
    /// Outward unit normals of `points`.
    pub(crate) normals: Vec<Vector>,
    /// All samples, in a fine grid.
    pub(crate) fine: SurfelGrid,
    /// The first samples, in a coarse grid, for the quick fits.
    pub(crate) coarse: SurfelGrid,
    /// Axis-aligned rotations (identity first) that map the shape onto itself; colour may still
    /// tell them apart.
    pub(crate) symmetries: Vec<Rotation>,
}

impl ModelTemplate {
    /// Samples `count` points (area-uniform) on `model`'s outer surface with a ChaCha8 stream
    /// seeded by `seed`; points buried inside another part are dropped.
    pub fn new(model: &ObjectModel, count: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let casters: Vec<RayCaster> = model.parts.iter().map(|p| RayCaster::new(&p.shape)).collect();
        let mut patches = Vec::new();
        for (k, part) in model.parts.iter().enumerate() {
            patches.extend(shape_patches(&part.shape).into_iter().map(|p| (k, p)));
        }
        let mut cumulative = Vec::with_capacity(patches.len());
        let mut total = 0.0;
        for (_, p) in &patches {
            total += p.area();
            cumulative.push(total);
        }
        let (mut points, mut normals) = (Vec::with_capacity(count), Vec::with_capacity(count));
        let mut labels = Vec::with_capacity(count);
        let mut draws = 0;
        while points.len() < count && draws < 4 * count && total > 0.0 {
            draws += 1;
            let x = rng.random::<f32>() * total;
            let i = cumulative.partition_point(|&c| c < x).min(patches.len() - 1);
            let (k, patch) = patches[i];
            let (p, n) = patch.sample(&mut rng);
            let pose = model.parts[k].pose;
            let (p, n) = (pose.transform_point(p), pose.rotation * n);
            let hidden = model.parts.iter().zip(&casters).enumerate().any(|(j, (other, caster))| {
                j != k && buried(caster, &other.shape, other.pose.inverse_transform_point(p), BURIED)
            });
            if !hidden {
                points.push(p);
                normals.push(n);
                labels.push(shows_label(model.parts[k].labelled, n));
            }
        }
        // The outer area is the share of the draws that were kept.
        let area = total * points.len() as f32 / draws.max(1) as f32;
        let fine = SurfelGrid::new(&points, &normals, &labels, FINE_CELL, area);
        let n = points.len().min(COARSE_SAMPLES);
        let coarse = SurfelGrid::new(&points[..n], &normals[..n], &labels[..n], COARSE_CELL, area);
        let mut template =
            Self { model: model.clone(), points, normals, fine, coarse, symmetries: Vec::new() };
        template.symmetries = axis_rotations().into_iter().filter(|&s| template.is_symmetry(s)).collect();
        template
    }

    /// The object model.
    pub fn model(&self) -> &ObjectModel {
        &self.model
    }

    /// Surface samples in the object frame.
    pub fn points(&self) -> &[Vector] {
        &self.points
    }

    /// The axis-aligned rotations (object frame, identity first) that map the shape onto itself.
    pub fn symmetries(&self) -> &[Rotation] {
        &self.symmetries
    }

    fn is_symmetry(&self, s: Rotation) -> bool {
        if (s.w.abs() - 1.0).abs() < 1e-6 {
            return true;
        }
        // Cheap rejection first: the bounding box (centred on the origin) must map onto itself.
        let half = self.model.local_aabb.half_extents();
        if ((s * half).abs() - half).abs().max_element() > SYMMETRY_TOL {
            return false;
        }
        let n = self.points.len().min(256);
        let fails = (0..n)
            .filter(|&i| {
                let (p, normal) = (s * self.points[i], s * self.normals[i]);
                // The coarse grid's cells reach twice its samples' spacing.
                !self.coarse.near_surface(p, normal, SYMMETRY_TOL)
            })
            .count();
        fails * 50 <= n
    }

    /// Object-frame centroid of the surface seen along world direction `view` with the object
    /// rotated by `rotation`, each sample weighted by its projected area (front faces only, so
    /// self-occlusion of non-convex objects is ignored); `None` when nothing faces the camera.
    pub(crate) fn visible_centroid(
        &self,
        rotation: Rotation,
        view: Vector,
        samples: usize,
    ) -> Option<Vector> {
        let v = rotation.inverse() * view;
        let (mut sum, mut weight) = (Vector::ZERO, 0.0);
        for (p, n) in self.points.iter().zip(&self.normals).take(samples) {
            let w = -n.dot(v);
            if w > 0.0 {
                sum += *p * w;
                weight += w;
            }
        }
        (weight > 0.0).then(|| sum / weight)
    }

    /// Object-frame centroid of what the camera would see of the object at `pose`: the first
    /// `samples` samples splatted into `bin`-pixel bins, the nearest one of each bin kept (a
    /// coarse z-buffer, so parts hidden behind others do not count), bins weighted equally
    /// like the pixels of the observed centroid. `None` when no sample lands in the image.
    pub(crate) fn splat_centroid(
        &self,
        pose: &Pose,
        camera: &CameraModel,
        samples: usize,
        bin: f32,
    ) -> Option<Vector> {
        let eye = camera.camera_to_world.translation;
        let mut splats = Vec::with_capacity(samples);
        let (mut lo, mut hi) = ((i32::MAX, i32::MAX), (i32::MIN, i32::MIN));
        for (k, (p, n)) in self.points.iter().zip(&self.normals).take(samples).enumerate() {
            let w = pose.transform_point(*p);
            if (pose.rotation * *n).dot(w - eye) >= 0.0 {
                continue;
            }
            let Some((u, v, z)) = camera.project_world(w) else { continue };
            let (bu, bv) = (fast_floor(u / bin), fast_floor(v / bin));
            lo = (lo.0.min(bu), lo.1.min(bv));
            hi = (hi.0.max(bu), hi.1.max(bv));
            splats.push((bu, bv, z, k));
        }
        if splats.is_empty() {
            return None;
        }
        let width = (hi.0 - lo.0 + 1) as usize;
        let mut nearest = vec![(f32::INFINITY, 0usize); width * (hi.1 - lo.1 + 1) as usize];
        for &(bu, bv, z, k) in &splats {
            let cell = &mut nearest[(bv - lo.1) as usize * width + (bu - lo.0) as usize];
            if z < cell.0 {
                *cell = (z, k);
            }
        }
        let (mut sum, mut count) = (Vector::ZERO, 0usize);
        for &(z, k) in &nearest {
            if z.is_finite() {
                sum += self.points[k];
                count += 1;
            }
        }
        Some(sum / count as f32)
    }

    /// World z of the object's lowest point at `pose` (support points, exact for the convex
    /// parts, rather than the looser bounding box of a tilted cylinder).
    pub(crate) fn lowest_z(&self, pose: &Pose) -> f32 {
        self.model
            .parts_at(*pose)
            .map(|(part_pose, shape)| match shape.as_support_map() {
                Some(s) => {
                    part_pose
                        .transform_point(s.local_support_point(part_pose.rotation.inverse() * -Vector::Z))
                        .z
                }
                None => shape.compute_aabb(&part_pose).mins.z,
            })
            .fold(f32::INFINITY, f32::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{Catalogue, ObjectClass};

    #[test]
    fn samples_lie_on_the_outer_surface() {
        // Invariant: every sample is on some part's boundary and inside no other part.
        let cat = Catalogue::builtin();
        for model in cat.models() {
            let t = ModelTemplate::new(model, 800, 1);
            assert!(t.points.len() > 700, "{}: {}", model.class, t.points.len());
            for (p, n) in t.points.iter().zip(&t.normals) {
                assert!((n.length() - 1.0).abs() < 1e-4);
                let d = model
                    .parts_at(Pose::IDENTITY)
                    .map(|(pose, s)| s.distance_to_point(&pose, *p, false))
                    .fold(f32::INFINITY, f32::min);
                assert!(d < 1e-3, "{}: {p:?} {d}", model.class);
            }
        }
    }

    #[test]
    fn symmetries_match_the_shapes() {
        let cat = Catalogue::builtin();
        for n in [700, 2000, 4000] {
            let count = |c| ModelTemplate::new(cat.model(c), n, 2).symmetries.len();
            assert_eq!(count(ObjectClass::SugarBox), 4, "{n} samples");
            assert_eq!(count(ObjectClass::BleachCleanser), 1, "{n} samples");
        }
        let count = |c| ModelTemplate::new(cat.model(c), 1500, 2).symmetries.len();
        // A box: identity and the three half turns.
        assert_eq!(count(ObjectClass::CrackerBox), 4);
        // The pitcher: its handle leaves only the half turn about the handle's axis.
        assert_eq!(count(ObjectClass::PitcherBase), 2);
        // The drill and the bottles (off-centre caps) have none.
        assert_eq!(count(ObjectClass::PowerDrill), 1);
        assert_eq!(count(ObjectClass::MustardBottle), 1);
        // A can: quarter turns about its axis and half turns across it.
        assert_eq!(count(ObjectClass::TomatoSoupCan), 8);
        assert_eq!(axis_rotations().len(), 24);
    }

    #[test]
    fn lowest_point_of_an_upright_object() {
        let cat = Catalogue::builtin();
        let model = cat.model(ObjectClass::PitcherBase);
        let t = ModelTemplate::new(model, 200, 0);
        let pose = Pose::from_translation(Vector::new(0.5, 0.0, 0.3));
        assert!((t.lowest_z(&pose) - (0.3 - model.rest_height())).abs() < 1e-5);
    }
}
