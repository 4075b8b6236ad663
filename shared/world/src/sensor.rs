//! What a real RGB-D camera does to the picture a perfect one would take: axial depth noise
//! growing with depth squared and with the surface's tilt, lateral noise at edges, missing
//! returns at depth discontinuities and grazing surfaces, millimetre quantisation, and RGB read
//! noise under a lighting gain.
//!
//! The depth model is Nguyen, Izadi and Lovell (2012), "Modeling Kinect Sensor Noise for
//! Improved 3D Reconstruction and Tracking" (docs/reference.md, section 13), fitted on a
//! structured-light camera at 0.5 to 3 m:
//!
//! - axial: `sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 /
//!   (pi/2 - theta)^2` metres, `theta` the angle between the surface normal and the ray;
//! - lateral: `sigma_L(theta) = 0.8 + 0.035 theta / (pi/2 - theta)` pixels.
//!
//! The dropout rules and the RGB figures are ours (docs/reference.md says which and why).
//! [`SensorModel::apply`] changes a rendered frame in place; the world applies it, and the
//! robot only ever sees its result.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};
use vision::Intrinsics;

use crate::WorldError;

/// The depth channel's errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthNoise {
    /// Axial noise at the reference depth, facing the camera, m.
    pub axial_base_m: f32,
    /// Growth of axial noise with `(z - axial_reference_m)^2`, 1/m.
    pub axial_quadratic: f32,
    /// Depth where axial noise is least, m.
    pub axial_reference_m: f32,
    /// Growth of axial noise with the surface's tilt, m^1.5.
    pub axial_tilt: f32,
    /// Lateral noise facing the camera, pixels.
    pub lateral_base_px: f32,
    /// Growth of lateral noise with `theta / (pi/2 - theta)`, pixels.
    pub lateral_tilt_px: f32,
    /// Surfaces tilted further than this from the ray return nothing, degrees.
    pub grazing_deg: f32,
    /// A pixel whose neighbours' depths differ from its own by more than this sits on a depth
    /// discontinuity, m.
    pub edge_jump_m: f32,
    /// Chance that a pixel on a discontinuity returns nothing (the projector's shadow).
    pub edge_dropout: f32,
    /// Depth resolution, m.
    pub quantum_m: f32,
}

impl DepthNoise {
    /// Nguyen, Izadi and Lovell's fit, with our dropout rules and a 1 mm quantum.
    pub const STRUCTURED_LIGHT: DepthNoise = DepthNoise {
        axial_base_m: 0.0012,
        axial_quadratic: 0.0019,
        axial_reference_m: 0.4,
        axial_tilt: 0.0001,
        lateral_base_px: 0.8,
        lateral_tilt_px: 0.035,
        grazing_deg: 80.0,
        edge_jump_m: 0.02,
        edge_dropout: 0.5,
        quantum_m: 0.001,
    };

    /// Axial standard deviation at depth `z` on a surface tilted `theta` radians from the ray, m.
    pub fn axial_sigma(&self, z: f32, theta: f32) -> f32 {
        let t = tilt_ratio(theta);
        self.axial_base_m
            + self.axial_quadratic * (z - self.axial_reference_m).powi(2)
            + self.axial_tilt / z.max(1e-3).sqrt() * t * t
    }

    /// Lateral standard deviation on a surface tilted `theta` radians from the ray, pixels.
    pub fn lateral_sigma_px(&self, theta: f32) -> f32 {
        self.lateral_base_px + self.lateral_tilt_px * tilt_ratio(theta)
    }
}

/// Whether a depth pixel holds a return (a positive depth; not 0, NaN or negative).
fn returned(d: f32) -> bool {
    d > 0.0
}

fn normal(rng: &mut ChaCha8Rng) -> f32 {
    StandardNormal.sample(rng)
}

/// `theta / (pi/2 - theta)`, bounded where the surface is edge-on.
fn tilt_ratio(theta: f32) -> f32 {
    let theta = theta.clamp(0.0, 89.0_f32.to_radians());
    theta / (std::f32::consts::FRAC_PI_2 - theta)
}

/// A camera's errors: depth, RGB read noise and the lighting's gain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorModel {
    /// The depth channel's errors.
    pub depth: DepthNoise,
    /// RGB read noise, 8-bit levels (standard deviation per channel).
    pub rgb_sigma: f32,
    /// Brightness of the scene's lighting relative to the nominal one.
    pub gain: f32,
}

impl SensorModel {
    /// A structured-light camera at the nominal lighting.
    pub const STRUCTURED_LIGHT: SensorModel =
        SensorModel { depth: DepthNoise::STRUCTURED_LIGHT, rgb_sigma: 2.0, gain: 1.0 };

    /// Applies the camera's errors to a rendered `rgb` and `depth` (z-depth, m, 0 where
    /// nothing was hit) from a camera with intrinsics `k`, drawing from `rng`.
    pub fn apply(
        &self,
        k: &Intrinsics,
        rgb: &mut [u8],
        depth: &mut [f32],
        rng: &mut ChaCha8Rng,
    ) -> Result<(), WorldError> {
        let n = k.pixel_count();
        if depth.len() != n {
            return Err(WorldError::BufferSize { buffer: "depth", got: depth.len(), expected: n });
        }
        if rgb.len() != 3 * n {
            return Err(WorldError::BufferSize { buffer: "rgb", got: rgb.len(), expected: 3 * n });
        }
        let clean = depth.to_vec();
        let surface = Surface::of(k, &clean, self.depth.edge_jump_m);
        let (w, h) = (k.width as i64, k.height as i64);
        let grazing = self.depth.grazing_deg.to_radians();
        for v in 0..h {
            for u in 0..w {
                let i = (v * w + u) as usize;
                if !returned(clean[i]) {
                    depth[i] = 0.0;
                    continue;
                }
                // Lateral noise: the return comes from a pixel's worth or so beside the ray.
                let sigma_l = self.depth.lateral_sigma_px(surface.tilt[i]);
                let du = (sigma_l * normal(rng)).round() as i64;
                let dv = (sigma_l * normal(rng)).round() as i64;
                let j = ((v + dv).clamp(0, h - 1) * w + (u + du).clamp(0, w - 1)) as usize;
                let z = clean[j];
                let shadowed = surface.edge[j] && rng.random::<f32>() < self.depth.edge_dropout;
                if !returned(z) || shadowed || surface.tilt[j] > grazing {
                    depth[i] = 0.0;
                    continue;
                }
                let sigma_z = self.depth.axial_sigma(z, surface.tilt[j]);
                let noisy = z + sigma_z * normal(rng);
                depth[i] = ((noisy / self.depth.quantum_m).round() * self.depth.quantum_m).max(0.0);
            }
        }
        // Read noise under the lighting's gain; a zero sigma leaves only the gain.
        let read = Normal::new(0.0_f32, self.rgb_sigma.max(0.0)).ok();
        for c in rgb.iter_mut() {
            let noise = read.map_or(0.0, |d| d.sample(rng));
            *c = (*c as f32 * self.gain + noise).round().clamp(0.0, 255.0) as u8;
        }
        Ok(())
    }
}

/// Per pixel of a clean depth image: the surface's tilt from the ray and whether it sits on a
/// depth discontinuity.
struct Surface {
    tilt: Vec<f32>,
    edge: Vec<bool>,
}

impl Surface {
    fn of(k: &Intrinsics, depth: &[f32], jump: f32) -> Surface {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut tilt = vec![0.0; depth.len()];
        let mut edge = vec![false; depth.len()];
        let point = |u: usize, v: usize| k.pixel_ray(u as u32, v as u32) * depth[v * w + u];
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let z = depth[i];
                if !returned(z) {
                    continue;
                }
                let (l, r) = (u.saturating_sub(1), (u + 1).min(w - 1));
                let (t, b) = (v.saturating_sub(1), (v + 1).min(h - 1));
                let around = [depth[v * w + l], depth[v * w + r], depth[t * w + u], depth[b * w + u]];
                if around.iter().any(|&d| !returned(d) || (d - z).abs() > jump) {
                    edge[i] = true;
                    continue;
                }
                let normal = (point(r, v) - point(l, v)).cross(point(u, b) - point(u, t));
                let ray = k.pixel_ray(u as u32, v as u32);
                let cos = normal.dot(ray).abs() / (normal.length() * ray.length()).max(1e-12);
                tilt[i] = cos.clamp(0.0, 1.0).acos();
            }
        }
        Surface { tilt, edge }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{environment, pile_camera};
    use crate::render::SceneRenderer;
    use rand_chacha::rand_core::SeedableRng;

    fn table_frame() -> crate::RgbdFrame {
        let mut r = SceneRenderer::new();
        r.add_static(&environment());
        r.render(&pile_camera())
    }

    /// The table with a cracker box standing off the middle.
    fn box_frame() -> crate::RgbdFrame {
        let catalogue = crate::Catalogue::builtin();
        let model = catalogue.model(crate::ObjectClass::CrackerBox);
        let camera = pile_camera();
        let below = camera.unproject(60, 60, 0.5);
        let at = math::Pose::from_translation(math::Vector::new(
            below.x,
            below.y,
            crate::layout::TABLE_TOP_Z + model.rest_height(),
        ));
        let mut r = SceneRenderer::new();
        r.add_static(&environment());
        r.add_object(model, at, 1, None);
        r.render(&camera)
    }

    #[test]
    fn axial_noise_follows_the_published_fit() {
        let d = DepthNoise::STRUCTURED_LIGHT;
        assert!((d.axial_sigma(0.4, 0.0) - 0.0012).abs() < 1e-7);
        assert!((d.axial_sigma(1.4, 0.0) - 0.0031).abs() < 1e-6);
        assert!(d.axial_sigma(0.6, 1.2) > 2.0 * d.axial_sigma(0.6, 0.0));
        assert!((d.lateral_sigma_px(0.0) - 0.8).abs() < 1e-7);
    }

    #[test]
    fn depth_noise_on_a_flat_table_patch_has_the_models_spread() {
        let clean = table_frame();
        let k = clean.camera.intrinsics;
        let mut noisy = clean.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        SensorModel::STRUCTURED_LIGHT.apply(&k, &mut noisy.rgb, &mut noisy.depth, &mut rng).unwrap();
        // A patch of table in the middle of the image, facing the camera.
        let w = k.width as usize;
        let (mut sum, mut sq, mut n, mut z_sum) = (0.0f64, 0.0f64, 0usize, 0.0f64);
        for v in 100..140 {
            for u in 140..180 {
                let (z, z0) = (noisy.depth[v * w + u], clean.depth[v * w + u]);
                assert!(z0 > 0.0, "the patch is table");
                if z > 0.0 {
                    let e = (z - z0) as f64;
                    sum += e;
                    sq += e * e;
                    n += 1;
                    z_sum += z0 as f64;
                }
            }
        }
        let mean = sum / n as f64;
        let sd = (sq / n as f64 - mean * mean).sqrt();
        let expected = DepthNoise::STRUCTURED_LIGHT.axial_sigma((z_sum / n as f64) as f32, 0.0) as f64;
        assert!(n > 1500, "{n} returns of 1600");
        assert!((sd / expected - 1.0).abs() < 0.2, "spread {sd} m, the model gives {expected} m");
        assert!(mean.abs() < 0.2 * expected, "biased by {mean} m");
        // Millimetre steps.
        assert!(noisy.depth.iter().all(|z| ((z * 1000.0) - (z * 1000.0).round()).abs() < 1e-3));
    }

    #[test]
    fn discontinuities_lose_returns_and_the_same_seed_gives_the_same_bytes() {
        let clean = box_frame();
        let k = clean.camera.intrinsics;
        let run = |seed| {
            let mut f = clean.clone();
            SensorModel::STRUCTURED_LIGHT
                .apply(&k, &mut f.rgb, &mut f.depth, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
            f
        };
        let (a, b, c) = (run(1), run(1), run(2));
        assert_eq!(a.depth, b.depth);
        assert_eq!(a.rgb, b.rgb);
        assert_ne!(a.depth, c.depth);
        assert_ne!(a.rgb, clean.rgb);
        let surface = Surface::of(&k, &clean.depth, DepthNoise::STRUCTURED_LIGHT.edge_jump_m);
        let edges: Vec<usize> = (0..clean.depth.len()).filter(|&i| surface.edge[i]).collect();
        assert!(edges.len() > 100, "the box's outline is a discontinuity ({} pixels)", edges.len());
        let lost = edges.iter().filter(|&&i| a.depth[i] == 0.0).count();
        assert!(lost * 4 > edges.len(), "{lost} of {} edge pixels lost", edges.len());
    }

    #[test]
    fn a_wrong_buffer_is_named() {
        let k = pile_camera().intrinsics;
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let e = SensorModel::STRUCTURED_LIGHT.apply(&k, &mut [0; 3], &mut [0.0; 1], &mut rng).unwrap_err();
        assert!(e.to_string().contains("depth"), "{e}");
    }
}
