//! The diffusion score network eps(x, t, Phi, cond), its noise schedule and pose normalisation
//! (as `training/reorient_train/diffusion.py`).

use crate::graph::{Graph, Input, Signature};
use crate::sampler::SamplerConfig;
use crate::scene_task::{PHI_DIM, PHI_TOKENS};
use crate::{Manifest, ModelError};

const SIGNATURE: Signature = Signature {
    inputs: &[
        ("x", &[-1, 7]),
        ("t", &[-1]),
        ("phi", &[1, PHI_TOKENS as i64, PHI_DIM as i64]),
        ("cond", &[-1]),
    ],
    outputs: &[("eps", &[-1, 7])],
};

/// x = ((x, y, z) - offset) / scale ++ (qx, qy, qz, qw), qw >= 0.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseNorm {
    pub offset: [f64; 3],
    pub scale: [f64; 3],
}

impl PoseNorm {
    /// Normalised -> pose (the quaternion as the sampler holds it, not renormalised).
    pub fn decode(&self, x: &[f64; 7]) -> [f64; 7] {
        let mut q = *x;
        for i in 0..3 {
            q[i] = x[i] * self.scale[i] + self.offset[i];
        }
        q
    }

    /// d pose / d x, per component.
    pub fn dq_dx(&self) -> [f64; 7] {
        [self.scale[0], self.scale[1], self.scale[2], 1.0, 1.0, 1.0, 1.0]
    }
}

/// abar[k], k = 0..=t_steps, abar[0] = 1: the cosine schedule (s = 0.008), betas clipped at 0.999.
pub fn alpha_bar(t_steps: usize) -> Vec<f64> {
    let s = 0.008;
    let f = |k: usize| {
        (((k as f64 / t_steps as f64) + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2).cos().powi(2)
    };
    let mut abar = Vec::with_capacity(t_steps + 1);
    abar.push(1.0);
    for k in 1..=t_steps {
        let beta = (1.0 - f(k) / f(k - 1)).min(0.999);
        let prev = abar[k - 1];
        abar.push(prev * (1.0 - beta));
    }
    abar
}

/// tau_1..tau_K: round(i T / K), ties to even as Python's `round`.
pub fn ddim_timesteps(k: usize, t_steps: usize) -> Result<Vec<usize>, ModelError> {
    if k == 0 || k > t_steps {
        return Err(ModelError::Input(format!("DDIM steps K={k} must lie in 1..={t_steps}")));
    }
    Ok((1..=k).map(|i| (i as f64 * t_steps as f64 / k as f64).round_ties_even() as usize).collect())
}

pub struct ScoreModel {
    graph: Graph,
    pub norm: PoseNorm,
    /// Training diffusion steps T.
    pub t_steps: usize,
    /// The sampler settings the model card chose (see [`SamplerConfig::from_json`]).
    pub defaults: SamplerConfig,
    x: Vec<f32>,
}

impl ScoreModel {
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, ModelError> {
        let graph = Graph::open(manifest, "diffusion", &SIGNATURE, threads)?;
        let meta = manifest.metadata(&graph.entry)?;
        let path = manifest.dir.join(&graph.entry.metadata);
        let bad = |what: &str| ModelError::Manifest {
            path: path.clone(),
            message: format!("{what} missing or malformed"),
        };
        let vec3 = |key: &str| -> Result<[f64; 3], ModelError> {
            let v = meta["pose_norm"][key].as_array().ok_or_else(|| bad(&format!("pose_norm.{key}")))?;
            let vals: Vec<f64> = v.iter().filter_map(|x| x.as_f64()).collect();
            <[f64; 3]>::try_from(vals).map_err(|_| bad(&format!("pose_norm.{key}")))
        };
        let norm = PoseNorm { offset: vec3("offset")?, scale: vec3("scale")? };
        let t_steps = meta["T"].as_u64().filter(|&t| t > 0).ok_or_else(|| bad("T"))? as usize;
        let defaults = sampler_defaults(&meta, &path)?;
        Ok(ScoreModel { graph, norm, t_steps, defaults, x: Vec::new() })
    }

    /// The sampler settings the diffusion model's card chose, read without opening the model
    /// (for a planner that reports them but does not sample).
    pub fn card_defaults(manifest: &Manifest) -> Result<SamplerConfig, ModelError> {
        let entry = manifest.entry("diffusion")?;
        sampler_defaults(&manifest.metadata(entry)?, &manifest.dir.join(&entry.metadata))
    }

    /// eps for rows `x` at step `t` (one step for every row), conditioned where `cond` is 1.
    pub fn eps(
        &mut self,
        x: &[[f64; 7]],
        t: f32,
        phi: &[f32],
        cond: &[f32],
    ) -> Result<Vec<[f64; 7]>, ModelError> {
        let n = x.len();
        if cond.len() != n || phi.len() != PHI_TOKENS * PHI_DIM {
            return Err(ModelError::Input(format!(
                "diffusion: {n} rows, {} cond flags, phi of {} values (expected {})",
                cond.len(),
                phi.len(),
                PHI_TOKENS * PHI_DIM
            )));
        }
        self.x.clear();
        self.x.extend(x.iter().flatten().map(|&v| v as f32));
        let ts = vec![t; n];
        let r = n as i64;
        let out = self.graph.run(&[
            Input::F32(vec![r, 7], &self.x),
            Input::F32(vec![r], &ts),
            Input::F32(vec![1, PHI_TOKENS as i64, PHI_DIM as i64], phi),
            Input::F32(vec![r], cond),
        ])?;
        let e = &out[0].1;
        Ok((0..n).map(|i| std::array::from_fn(|j| f64::from(e[7 * i + j]))).collect())
    }
}

/// The card's `sampler_defaults` (`path` names the card in an error).
fn sampler_defaults(meta: &serde_json::Value, path: &std::path::Path) -> Result<SamplerConfig, ModelError> {
    SamplerConfig::from_json(&meta["sampler_defaults"])
        .map_err(|message| ModelError::Manifest { path: path.to_path_buf(), message })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_is_decreasing_from_one() {
        let a = alpha_bar(200);
        assert_eq!(a.len(), 201);
        assert_eq!(a[0], 1.0);
        assert!(a.windows(2).all(|w| w[1] < w[0]));
        assert!(a[200] > 0.0 && a[200] < 1e-3);
    }

    #[test]
    fn timesteps_round_like_python() {
        assert_eq!(ddim_timesteps(20, 200).expect("valid"), (1..=20).map(|i| 10 * i).collect::<Vec<_>>());
        // 200 / 16 = 12.5: Python's round(12.5) = 12, round(37.5) = 38
        let t = ddim_timesteps(16, 200).expect("valid");
        assert_eq!((t[0], t[2]), (12, 38));
        assert!(ddim_timesteps(0, 200).is_err() && ddim_timesteps(201, 200).is_err());
    }

    #[test]
    fn decode_inverts_the_position_normalisation() {
        let n = PoseNorm { offset: [0.4, -0.4, 0.1], scale: [0.1, 0.2, 0.03] };
        let q = n.decode(&[1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert!((q[0] - 0.5).abs() < 1e-12 && (q[1] + 0.6).abs() < 1e-12 && (q[2] - 0.1).abs() < 1e-12);
        assert_eq!(&q[3..], &[0.0, 0.0, 0.0, 1.0]);
    }
}
