//! The guided DDIM sampler (paper Section V), the same equations and the same order of
//! operations as the reference in `training/reorient_train/sampler.py`:
//!
//! ```text
//! eps~  = clip(eps(x, k, Phi) + w_c (eps(x, k, Phi) - eps(x, k, empty)))  one call, 2N rows
//! x0^   = (x - sqrt(1 - a) eps~) / sqrt(a)
//! g     = beta (sum_i w_i 2 (1 - M_i(q(x0^))) dM_i/dq * dq/dx / sqrt(a) + sigma_g z_k)
//!       = -beta grad_{x_k} sum_i w_i [1 - M_i]^2 + noise   (eps~ held fixed)
//! eps_k = clip(eps~ - sqrt(1 - a) g)
//! x     = sqrt(a') (x - sqrt(1 - a) eps_k) / sqrt(a) + sqrt(1 - a') eps_k      (DDIM, eta 0)
//! ```
//! with a = abar(tau_i), a' = abar(tau_{i-1}) (1 after the last step), beta = 1 - a / a'.
//! clip(eps) clips the x0^ that eps implies to [`X0_CLIP`] and re-derives eps ("clip denoised":
//! abar_T ~ 6e-8 would otherwise amplify every error ~4000-fold at the first steps).
//! Arithmetic between graph calls is f64; graphs take f32. All randomness is in [`Noise`],
//! drawn from a seed ([`Noise::draw`]) or given (the parity fixture).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::diffusion::{alpha_bar, ddim_timesteps};
use crate::{Feasibility, FeasibilityInput, ModelError, ScoreModel};

/// Bounds of x0^ in the normalised space: +-3 standard deviations of the position, the unit
/// quaternion's components (as `training/reorient_train/sampler.py`).
pub const X0_CLIP: [f64; 7] = [3.0, 3.0, 3.0, 1.0, 1.0, 1.0, 1.0];

/// eps with its implied x0^ clipped to [`X0_CLIP`], re-derived from the clipped x0^.
fn clip_eps(x: &[f64; 7], eps: &mut [f64; 7], a: f64) {
    for j in 0..7 {
        let x0 = ((x[j] - (1.0 - a).sqrt() * eps[j]) / a.sqrt()).clamp(-X0_CLIP[j], X0_CLIP[j]);
        eps[j] = (x[j] - a.sqrt() * x0) / (1.0 - a).sqrt();
    }
}

/// Sampler settings (defaults: the paper's K = 20, 40 drawn, 10 kept).
#[derive(Debug, Clone, PartialEq)]
pub struct SamplerConfig {
    pub steps: usize,
    pub samples: usize,
    pub keep: usize,
    pub w_c: f64,
    pub w1: f64,
    pub w2: f64,
    pub sigma_g: f64,
    pub guidance: bool,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            steps: 20,
            samples: 40,
            keep: 10,
            w_c: 1.0,
            w1: 1.0,
            w2: 1.0,
            sigma_g: 0.0,
            guidance: true,
        }
    }
}

impl SamplerConfig {
    /// The settings a model card records (`diffusion.json`'s `sampler_defaults`, written by
    /// `reorient-train sampler`): every key required; `null` (not recorded) gives the built-in
    /// defaults. `guidance` stays on: the planner decides it. Errors name the bad key.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, String> {
        if v.is_null() {
            return Ok(SamplerConfig::default());
        }
        let f =
            |k: &str| v[k].as_f64().ok_or_else(|| format!("sampler_defaults.{k} missing or not a number"));
        let u = |k: &str| {
            v[k].as_u64()
                .map(|x| x as usize)
                .ok_or_else(|| format!("sampler_defaults.{k} missing or not a count"))
        };
        Ok(SamplerConfig {
            steps: u("steps")?,
            samples: u("samples")?,
            keep: u("keep")?,
            w_c: f("w_c")?,
            w1: f("w1")?,
            w2: f("w2")?,
            sigma_g: f("sigma_g")?,
            guidance: true,
        })
    }
}

/// x_K and the guidance noise z_k (standard normal).
#[derive(Debug, Clone)]
pub struct Noise {
    /// x_K, one row per sample (N).
    pub x_init: Vec<[f64; 7]>,
    /// The guidance noise, `z[k][n]`: K steps of N samples.
    pub z: Vec<Vec<[f64; 7]>>,
}

impl Noise {
    /// Standard normal noise for `cfg` from ChaCha8 seeded with `seed` (Box-Muller on f64 uniforms).
    pub fn draw(cfg: &SamplerConfig, seed: u64) -> Noise {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || {
            let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let mut row = || -> [f64; 7] { std::array::from_fn(|_| normal()) };
        let x_init = (0..cfg.samples).map(|_| row()).collect();
        let z = (0..cfg.steps).map(|_| (0..cfg.samples).map(|_| row()).collect()).collect();
        Noise { x_init, z }
    }
}

/// One request: the scene's Phi, the feasibility inputs and one grasp pair per sample.
pub struct Request<'a> {
    pub phi: &'a [f32],
    pub m1: &'a FeasibilityInput,
    pub m2: &'a FeasibilityInput,
    /// Pick grasp per sample (object frame point + outward normal).
    pub eta1: &'a [[f32; 6]],
    /// Place grasp per sample.
    pub eta2: &'a [[f32; 6]],
}

/// Every sample, its scores, and the kept ones best first.
#[derive(Debug, Clone)]
pub struct Samples {
    /// Poses x y z qx qy qz qw, quaternion unit and qw >= 0.
    pub poses: Vec<[f32; 7]>,
    pub m1: Vec<f32>,
    pub m2: Vec<f32>,
    /// Indices of the `keep` best by M1 * M2 (ties: lower index first).
    pub order: Vec<usize>,
    /// x after each step (for the parity test and plots).
    pub trace: Vec<Vec<[f64; 7]>>,
}

/// The graphs a sampler runs.
pub struct SamplerModels<'m> {
    pub diffusion: &'m mut ScoreModel,
    pub m1: &'m mut Feasibility,
    pub m2: &'m mut Feasibility,
}

/// Draws `cfg.samples` poses for `req` with `noise`.
pub fn sample(
    models: &mut SamplerModels<'_>,
    req: &Request<'_>,
    cfg: &SamplerConfig,
    noise: &Noise,
) -> Result<Samples, ModelError> {
    let n = cfg.samples;
    if noise.x_init.len() != n || noise.z.len() != cfg.steps || noise.z.iter().any(|z| z.len() != n) {
        return Err(ModelError::Input(format!(
            "sampler noise for {} samples x {} steps, configured N={n}, K={}",
            noise.x_init.len(),
            noise.z.len(),
            cfg.steps
        )));
    }
    if req.eta1.len() != n || req.eta2.len() != n {
        return Err(ModelError::Input(format!(
            "sampler: {} pick and {} place grasps for {n} samples (one each per sample)",
            req.eta1.len(),
            req.eta2.len()
        )));
    }
    if cfg.keep > n {
        return Err(ModelError::Input(format!("sampler: keep {} of {n} samples", cfg.keep)));
    }
    let t_steps = models.diffusion.t_steps;
    let abar = alpha_bar(t_steps);
    let taus = ddim_timesteps(cfg.steps, t_steps)?;
    let norm = models.diffusion.norm.clone();
    let dq_dx = norm.dq_dx();
    let cond: Vec<f32> = (0..2 * n).map(|i| if i < n { 1.0 } else { 0.0 }).collect();
    let mut x = noise.x_init.clone();
    let mut both = Vec::with_capacity(2 * n);
    let mut trace = Vec::with_capacity(cfg.steps);
    for i in (1..=cfg.steps).rev() {
        let k = taus[i - 1];
        let a = abar[k];
        let a_prev = if i > 1 { abar[taus[i - 2]] } else { 1.0 };
        both.clear();
        both.extend_from_slice(&x);
        both.extend_from_slice(&x);
        let e = models.diffusion.eps(&both, k as f32, req.phi, &cond)?;
        let mut eps: Vec<[f64; 7]> =
            (0..n).map(|r| std::array::from_fn(|j| e[r][j] + cfg.w_c * (e[r][j] - e[n + r][j]))).collect();
        for r in 0..n {
            clip_eps(&x[r], &mut eps[r], a);
        }
        if cfg.guidance {
            let q0: Vec<[f32; 7]> = (0..n)
                .map(|r| {
                    let x0: [f64; 7] =
                        std::array::from_fn(|j| (x[r][j] - (1.0 - a).sqrt() * eps[r][j]) / a.sqrt());
                    norm.decode(&x0).map(|v| v as f32)
                })
                .collect();
            let beta = 1.0 - a / a_prev;
            let mut acc = vec![[0.0f64; 7]; n];
            for (model, input, eta, w) in
                [(&mut *models.m1, req.m1, req.eta1, cfg.w1), (&mut *models.m2, req.m2, req.eta2, cfg.w2)]
            {
                let (s, grad) = model.score_and_grad(input, eta, &q0)?;
                for r in 0..n {
                    let f = w * 2.0 * (1.0 - f64::from(s[r]));
                    for j in 0..7 {
                        acc[r][j] += f * f64::from(grad[r][j]) * dq_dx[j];
                    }
                }
            }
            let z = &noise.z[cfg.steps - i];
            for r in 0..n {
                for j in 0..7 {
                    let g = beta * (acc[r][j] / a.sqrt() + cfg.sigma_g * z[r][j]);
                    eps[r][j] -= (1.0 - a).sqrt() * g;
                }
                clip_eps(&x[r], &mut eps[r], a);
            }
        }
        for r in 0..n {
            for j in 0..7 {
                let x0 = (x[r][j] - (1.0 - a).sqrt() * eps[r][j]) / a.sqrt();
                x[r][j] = a_prev.sqrt() * x0 + (1.0 - a_prev).sqrt() * eps[r][j];
            }
        }
        trace.push(x.clone());
    }
    let poses: Vec<[f32; 7]> = x
        .iter()
        .map(|xr| {
            let mut q = norm.decode(xr);
            let len = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
            let sign = if q[6] / len < 0.0 { -1.0 } else { 1.0 };
            for v in &mut q[3..] {
                *v = sign * *v / len;
            }
            q.map(|v| v as f32)
        })
        .collect();
    let m1 = models.m1.score(req.m1, req.eta1, &poses)?;
    let m2 = models.m2.score(req.m2, req.eta2, &poses)?;
    let order = rank(&m1, &m2, cfg.keep);
    Ok(Samples { poses, m1, m2, order, trace })
}

/// The `keep` best indices by M1 * M2 (f64 product), ties to the lower index.
pub fn rank(m1: &[f32], m2: &[f32], keep: usize) -> Vec<usize> {
    let prod: Vec<f64> = m1.iter().zip(m2).map(|(a, b)| f64::from(*a) * f64::from(*b)).collect();
    let mut idx: Vec<usize> = (0..prod.len()).collect();
    idx.sort_by(|&i, &j| prod[j].total_cmp(&prod[i]).then(i.cmp(&j)));
    idx.truncate(keep);
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_seeded_and_standard_normal() {
        let cfg = SamplerConfig { samples: 400, steps: 5, ..Default::default() };
        let a = Noise::draw(&cfg, 3);
        let b = Noise::draw(&cfg, 3);
        assert_eq!(a.x_init, b.x_init);
        assert_ne!(a.x_init, Noise::draw(&cfg, 4).x_init);
        let v: Vec<f64> = a.z.iter().flatten().flatten().copied().collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "mean {mean} var {var}");
    }

    #[test]
    fn settings_from_the_model_card() {
        let v = serde_json::json!({"steps": 10, "samples": 40, "keep": 5, "w_c": 1.5, "w1": 10.0, "w2": 9.0,
                                   "sigma_g": 1.0, "guidance": true});
        let c = SamplerConfig::from_json(&v).expect("complete");
        assert_eq!((c.steps, c.keep, c.w_c, c.w2), (10, 5, 1.5, 9.0));
        assert_eq!(SamplerConfig::from_json(&serde_json::Value::Null), Ok(SamplerConfig::default()));
        let err = SamplerConfig::from_json(&serde_json::json!({"steps": 10})).expect_err("incomplete");
        assert!(err.contains("sampler_defaults.samples"), "{err}");
    }

    #[test]
    fn rank_orders_by_product_then_index() {
        let m1 = [0.5, 0.9, 0.5, 1.0];
        let m2 = [1.0, 0.1, 1.0, 0.2];
        assert_eq!(rank(&m1, &m2, 3), vec![0, 2, 3]);
    }
}
