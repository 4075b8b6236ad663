//! Exact ray casts against the convex pieces the camera draws.
//!
//! parry casts rays against cylinders and convex hulls with a support-map (GJK) iteration that
//! can flip between hit and miss for rays grazing an edge when the direction changes in its last
//! bit. The camera needs every pixel decided the same way every time, so pieces are intersected
//! here in closed form:
//! - convex polytopes (cuboids, hulls) as the intersection of their face half-spaces
//!   `n . x <= d`: the ray is inside on `[max t_enter, min t_exit]`;
//! - cylinders (axis y, parry's convention) as an infinite cylinder `x^2 + z^2 <= r^2`
//!   intersected with the slab `|y| <= h`.
//!
//! Anything else falls back to parry.

use math::Vector;
use parry3d::query::Ray;
use parry3d::shape::SharedShape;

/// A shape prepared for ray casting in its local frame.
#[derive(Clone)]
pub enum RayCaster {
    /// Half-spaces `normal . x <= offset` (unit normals).
    Polytope(Vec<(Vector, f32)>),
    /// A cylinder along local y.
    Cylinder {
        /// Half height along y.
        half_height: f32,
        /// Radius.
        radius: f32,
    },
    /// Any other shape, cast by parry.
    Parry(SharedShape),
}

/// The entry interval bookkeeping: the ray is inside on `[enter, exit]`; `normal` is the outward
/// normal of the constraint that set `enter`.
struct Interval {
    enter: f32,
    exit: f32,
    normal: Vector,
}

impl Interval {
    fn all() -> Self {
        Self { enter: f32::NEG_INFINITY, exit: f32::INFINITY, normal: Vector::ZERO }
    }

    /// Intersects with the half-space `n . x <= d`; false when the ray misses.
    fn clip_plane(&mut self, ray: &Ray, n: Vector, d: f32) -> bool {
        let denom = n.dot(ray.dir);
        let dist = d - n.dot(ray.origin);
        if denom.abs() < 1e-12 {
            return dist >= 0.0;
        }
        let t = dist / denom;
        if denom < 0.0 {
            if t > self.enter {
                self.enter = t;
                self.normal = n;
            }
        } else if t < self.exit {
            self.exit = t;
        }
        self.enter <= self.exit
    }

    /// The first hit at or after t = 0 and at most `max_t` (t = 0 when the origin is inside).
    fn hit(&self, max_t: f32) -> Option<(f32, Vector)> {
        if self.enter > self.exit || self.exit < 0.0 {
            return None;
        }
        let t = self.enter.max(0.0);
        (t <= max_t).then_some((t, self.normal))
    }
}

impl RayCaster {
    /// Prepares `shape`.
    pub fn new(shape: &SharedShape) -> Self {
        if let Some(c) = shape.as_cuboid() {
            let h = c.half_extents;
            let planes = [Vector::X, Vector::Y, Vector::Z]
                .into_iter()
                .zip(h.to_array())
                .flat_map(|(axis, e)| [(axis, e), (-axis, e)])
                .collect();
            return Self::Polytope(planes);
        }
        if let Some(c) = shape.as_cylinder() {
            return Self::Cylinder { half_height: c.half_height, radius: c.radius };
        }
        if let Some(p) = shape.as_convex_polyhedron() {
            let points = p.points();
            let adj = p.vertices_adj_to_face();
            let planes = p
                .faces()
                .iter()
                .map(|f| {
                    let v = points[adj[f.first_vertex_or_edge as usize] as usize];
                    (f.normal, f.normal.dot(v))
                })
                .collect();
            return Self::Polytope(planes);
        }
        Self::Parry(shape.clone())
    }

    /// Time of impact and outward unit normal of a local-frame ray (solid: a ray starting inside
    /// hits at 0), or `None` if it misses before `max_t`.
    #[inline]
    pub fn cast(&self, ray: &Ray, max_t: f32) -> Option<(f32, Vector)> {
        match self {
            Self::Polytope(planes) => {
                let mut span = Interval::all();
                for &(n, d) in planes {
                    if !span.clip_plane(ray, n, d) {
                        return None;
                    }
                }
                span.hit(max_t)
            }
            Self::Cylinder { half_height, radius } => {
                let mut span = Interval::all();
                if !span.clip_plane(ray, Vector::Y, *half_height)
                    || !span.clip_plane(ray, -Vector::Y, *half_height)
                {
                    return None;
                }
                // Side: (ox + t dx)^2 + (oz + t dz)^2 <= r^2.
                let (o, d) = (ray.origin, ray.dir);
                let a = d.x * d.x + d.z * d.z;
                let b = 2.0 * (o.x * d.x + o.z * d.z);
                let c = o.x * o.x + o.z * o.z - radius * radius;
                if a < 1e-12 {
                    if c > 0.0 {
                        return None;
                    }
                } else {
                    let disc = b * b - 4.0 * a * c;
                    if disc < 0.0 {
                        return None;
                    }
                    let sq = disc.sqrt();
                    let (t0, t1) = ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a));
                    if t0 > span.enter {
                        let p = o + d * t0;
                        span.enter = t0;
                        span.normal = Vector::new(p.x, 0.0, p.z).normalize_or_zero();
                    }
                    span.exit = span.exit.min(t1);
                }
                span.hit(max_t)
            }
            Self::Parry(shape) => {
                shape.cast_local_ray_and_get_normal(ray, max_t, true).map(|h| (h.time_of_impact, h.normal))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f32; 3], d: [f32; 3]) -> Ray {
        Ray::new(o.into(), Vector::from(d).normalize())
    }

    #[test]
    fn agrees_with_parry_away_from_edges() {
        let shapes = [
            SharedShape::cuboid(0.1, 0.05, 0.2),
            SharedShape::cylinder(0.1, 0.05),
            // An octagonal prism tapering to the top, like a bottle body.
            SharedShape::convex_hull(
                &(0..16)
                    .map(|i| {
                        let a = (i % 8) as f32 * std::f32::consts::FRAC_PI_4;
                        let (r, z) = if i < 8 { (0.05, -0.1) } else { (0.03, 0.1) };
                        Vector::new(r * a.cos(), r * a.sin(), z)
                    })
                    .collect::<Vec<_>>(),
            )
            .unwrap(),
        ];
        let (mut compared, mut disagreed) = (0, 0);
        for shape in &shapes {
            let caster = RayCaster::new(shape);
            assert!(!matches!(caster, RayCaster::Parry(_)));
            let aabb = shape.compute_local_aabb();
            for i in 0..400 {
                // From a sphere of radius 0.5 toward a point in the middle of the shape.
                let a = i as f32 * 0.37;
                let from =
                    Vector::new(a.cos() * (0.3 * a).cos(), (0.3 * a).sin(), a.sin() * (0.3 * a).cos()) * 0.5;
                let f = Vector::new((1.7 * a).sin(), (2.3 * a).cos(), (3.1 * a).sin()) * 0.3;
                let to = aabb.center() + aabb.half_extents() * f;
                let r = Ray::new(from, (to - from).normalize());
                // parry's casts are iterative (millimetres off, and unstable at edges): they
                // must agree (hit or miss, distance within 5 mm) for almost every ray.
                let ours = caster.cast(&r, 10.0);
                match (ours, shape.cast_local_ray(&r, 10.0, true)) {
                    (Some((t, _)), Some(theirs)) if (t - theirs).abs() < 5e-3 => compared += 1,
                    (None, None) => compared += 1,
                    _ => disagreed += 1,
                }
                // Exactness: the hit point is on the boundary, outward normal included.
                if let Some((t, n)) = ours {
                    let p = r.point_at(t);
                    let outside = |q: Vector| match &caster {
                        RayCaster::Polytope(planes) => {
                            planes.iter().map(|(n, d)| n.dot(q) - d).fold(f32::MIN, f32::max)
                        }
                        RayCaster::Cylinder { half_height, radius } => {
                            (q.y.abs() - half_height).max(Vector::new(q.x, 0.0, q.z).length() - radius)
                        }
                        RayCaster::Parry(_) => unreachable!(),
                    };
                    assert!(outside(p).abs() < 1e-5, "{r:?}: {}", outside(p));
                    assert!(
                        outside(p + n * 1e-3) > 0.9e-3 && outside(p - n * 1e-3) < 0.0,
                        "{r:?}: normal {n:?}"
                    );
                }
            }
        }
        assert!(disagreed * 20 < compared, "{disagreed} of {compared}");
        assert!(compared > 300, "{compared}");
    }

    #[test]
    fn cylinder_sides_and_caps() {
        let c = RayCaster::new(&SharedShape::cylinder(0.1, 0.05));
        let (t, n) = c.cast(&ray([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), 10.0).unwrap();
        assert!((t - 0.95).abs() < 1e-6 && (n - Vector::X).length() < 1e-6);
        let (t, n) = c.cast(&ray([0.01, 1.0, 0.0], [0.0, -1.0, 0.0]), 10.0).unwrap();
        assert!((t - 0.9).abs() < 1e-6 && (n - Vector::Y).length() < 1e-6);
        assert!(c.cast(&ray([0.06, 1.0, 0.0], [0.0, -1.0, 0.0]), 10.0).is_none());
        assert!(c.cast(&ray([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), 0.5).is_none());
        // Inside: hit at 0.
        assert_eq!(c.cast(&ray([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 1.0).unwrap().0, 0.0);
    }

    #[test]
    fn box_faces() {
        let c = RayCaster::new(&SharedShape::cuboid(0.1, 0.2, 0.3));
        let (t, n) = c.cast(&ray([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]), 10.0).unwrap();
        assert!((t - 0.7).abs() < 1e-6 && (n - Vector::Z).length() < 1e-6);
        assert!(c.cast(&ray([0.2, 0.0, 1.0], [0.0, 0.0, -1.0]), 10.0).is_none());
        assert!(c.cast(&ray([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]), 10.0).is_none());
    }
}
