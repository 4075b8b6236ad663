//! A feasibility model (M1 pick, M2 place) as three graphs: the heightmap encoder (once per
//! request), score and gradient for a fixed batch (guidance), score for any batch (ranking).

use crate::graph::{Graph, Input, Signature};
use crate::{Manifest, ModelError};

/// Rows of the score-and-gradient graph (the sampler's 40 samples).
pub const GRAD_BATCH: usize = 40;
pub const FEATURE_DIM: usize = 64;
pub const HEIGHTMAP_SIZE: usize = 128;

/// The per-request inputs besides the candidate poses.
#[derive(Debug, Clone)]
pub struct FeasibilityInput {
    /// The encoder's output for the request's heightmap.
    pub feature: Vec<f32>,
    pub class_index: usize,
    /// The target's pose in the pile, x y z qx qy qz qw.
    pub object_pose: [f32; 7],
}

pub struct Feasibility {
    pub name: String,
    encoder: Graph,
    grad: Graph,
    score: Graph,
    num_classes: usize,
}

impl Feasibility {
    /// Opens `name`_encoder, `name` and `name`_score (`name` is "m1" or "m2").
    pub fn open(manifest: &Manifest, name: &str, threads: usize) -> Result<Self, ModelError> {
        let num_classes = class_count(manifest, name)?;
        const B: i64 = GRAD_BATCH as i64;
        const F: i64 = FEATURE_DIM as i64;
        let encoder = open_encoder(manifest, name, threads)?;
        let grad = Graph::open(
            manifest,
            name,
            &Signature {
                inputs: &[
                    ("feature", &[B, F]),
                    ("class_onehot", &[B, -1]),
                    ("object_pose", &[B, 7]),
                    ("grasp", &[B, 6]),
                    ("q", &[B, 7]),
                ],
                outputs: &[("score", &[B]), ("grad_q", &[B, 7])],
            },
            threads,
        )?;
        let score = Graph::open(
            manifest,
            &format!("{name}_score"),
            &Signature {
                inputs: &[
                    ("feature", &[-1, F]),
                    ("class_onehot", &[-1, -1]),
                    ("object_pose", &[-1, 7]),
                    ("grasp", &[-1, 6]),
                    ("q", &[-1, 7]),
                ],
                outputs: &[("score", &[-1])],
            },
            threads,
        )?;
        Ok(Feasibility { name: name.to_string(), encoder, grad, score, num_classes })
    }

    pub fn num_classes(&self) -> usize {
        self.num_classes
    }

    /// The encoder's feature of a 128 x 128 heightmap (metres; NaN = unobserved, fed as 0).
    pub fn encode(&mut self, heightmap: &[f32]) -> Result<Vec<f32>, ModelError> {
        encode_heightmap(&mut self.encoder, &self.name, heightmap)
    }

    fn rows(&self, input: &FeasibilityInput, n: usize) -> Result<[Vec<f32>; 3], ModelError> {
        request_rows(&self.name, input, self.num_classes, n)
    }

    /// Scores and d score / d q for `grasps.len()` candidates (any count: run in padded chunks
    /// of [`GRAD_BATCH`]). `grasps` are object-frame point + outward normal.
    pub fn score_and_grad(
        &mut self,
        input: &FeasibilityInput,
        grasps: &[[f32; 6]],
        q: &[[f32; 7]],
    ) -> Result<(Vec<f32>, Vec<[f32; 7]>), ModelError> {
        check_rows(&self.name, grasps.len(), q.len())?;
        let [feature, onehot, pose] = self.rows(input, GRAD_BATCH)?;
        let c = self.num_classes as i64;
        let b = GRAD_BATCH as i64;
        let mut scores = Vec::with_capacity(q.len());
        let mut grads = Vec::with_capacity(q.len());
        for start in (0..q.len()).step_by(GRAD_BATCH) {
            let end = (start + GRAD_BATCH).min(q.len());
            let pad = |i: usize| (start + i).min(end - 1);
            let g: Vec<f32> = (0..GRAD_BATCH).flat_map(|i| grasps[pad(i)]).collect();
            let qq: Vec<f32> = (0..GRAD_BATCH).flat_map(|i| q[pad(i)]).collect();
            let out = self.grad.run(&[
                Input::F32(vec![b, FEATURE_DIM as i64], &feature),
                Input::F32(vec![b, c], &onehot),
                Input::F32(vec![b, 7], &pose),
                Input::F32(vec![b, 6], &g),
                Input::F32(vec![b, 7], &qq),
            ])?;
            let (s, gr) = (&out[0].1, &out[1].1);
            for i in 0..end - start {
                scores.push(s[i]);
                let mut row = [0.0; 7];
                row.copy_from_slice(&gr[7 * i..7 * i + 7]);
                grads.push(row);
            }
        }
        Ok((scores, grads))
    }

    /// Scores only, one call for any number of candidates.
    pub fn score(
        &mut self,
        input: &FeasibilityInput,
        grasps: &[[f32; 6]],
        q: &[[f32; 7]],
    ) -> Result<Vec<f32>, ModelError> {
        check_rows(&self.name, grasps.len(), q.len())?;
        let n = q.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let [feature, onehot, pose] = self.rows(input, n)?;
        let g: Vec<f32> = grasps.iter().flatten().copied().collect();
        let qq: Vec<f32> = q.iter().flatten().copied().collect();
        let r = n as i64;
        let out = self.score.run(&[
            Input::F32(vec![r, FEATURE_DIM as i64], &feature),
            Input::F32(vec![r, self.num_classes as i64], &onehot),
            Input::F32(vec![r, 7], &pose),
            Input::F32(vec![r, 6], &g),
            Input::F32(vec![r, 7], &qq),
        ])?;
        Ok(out.into_iter().next().map(|(_, d)| d).unwrap_or_default())
    }
}

/// The class count of `name`'s `class_onehot` input, as the manifest lists it.
pub(crate) fn class_count(manifest: &Manifest, name: &str) -> Result<usize, ModelError> {
    let entry = manifest.entry(name)?;
    entry
        .inputs
        .iter()
        .find(|i| i.name == "class_onehot")
        .and_then(|i| i.shape.get(1).copied())
        .filter(|&n| n > 0)
        .map(|n| n as usize)
        .ok_or_else(|| ModelError::Signature {
            path: manifest.dir.join(&entry.file),
            message: "class_onehot has no fixed class count in the manifest".into(),
        })
}

/// `name`_encoder: a 128 x 128 heightmap to its [`FEATURE_DIM`] feature.
pub(crate) fn open_encoder(manifest: &Manifest, name: &str, threads: usize) -> Result<Graph, ModelError> {
    const F: i64 = FEATURE_DIM as i64;
    Graph::open(
        manifest,
        &format!("{name}_encoder"),
        &Signature { inputs: &[("heightmap", &[1, 1, 128, 128])], outputs: &[("feature", &[1, F])] },
        threads,
    )
}

/// `encoder`'s feature of a 128 x 128 heightmap (metres; NaN = unobserved, fed as 0).
pub(crate) fn encode_heightmap(
    encoder: &mut Graph,
    name: &str,
    heightmap: &[f32],
) -> Result<Vec<f32>, ModelError> {
    if heightmap.len() != HEIGHTMAP_SIZE * HEIGHTMAP_SIZE {
        return Err(ModelError::Input(format!(
            "{name}: heightmap of {} cells, expected {}",
            heightmap.len(),
            HEIGHTMAP_SIZE * HEIGHTMAP_SIZE
        )));
    }
    let hm: Vec<f32> = heightmap.iter().map(|&h| if h.is_finite() { h } else { 0.0 }).collect();
    let out = encoder.run(&[Input::F32(vec![1, 1, 128, 128], &hm)])?;
    Ok(out.into_iter().next().map(|(_, d)| d).unwrap_or_default())
}

/// The per-request inputs repeated for `n` rows: feature, class one-hot, object pose.
fn request_rows(
    name: &str,
    input: &FeasibilityInput,
    num_classes: usize,
    n: usize,
) -> Result<[Vec<f32>; 3], ModelError> {
    if input.feature.len() != FEATURE_DIM || input.class_index >= num_classes {
        return Err(ModelError::Input(format!(
            "{name}: feature of {} values (expected {FEATURE_DIM}), class {} of {num_classes}",
            input.feature.len(),
            input.class_index,
        )));
    }
    let feature = input.feature.repeat(n);
    let mut onehot = vec![0.0; n * num_classes];
    for r in 0..n {
        onehot[r * num_classes + input.class_index] = 1.0;
    }
    Ok([feature, onehot, input.object_pose.repeat(n)])
}

fn check_rows(name: &str, grasps: usize, poses: usize) -> Result<(), ModelError> {
    if grasps != poses {
        return Err(ModelError::Input(format!(
            "{name}: {grasps} grasps for {poses} poses (one per pose expected)"
        )));
    }
    Ok(())
}
