//! ReorientBot's own networks (`training/reorient_train/reorientbot.py`), each a heightmap
//! encoder (once per request) and a graph of the network on every pair of G grasps and N
//! candidate poses of one request:
//! - [`Pickable`] (its stage 1): per pose, the probability that a place grasp reaches the object
//!   once it has settled there, averaged over the grasps;
//! - [`Reorientable`] (its stage 2): per pick grasp and pose, the graspable, placable and
//!   reorientable probabilities and the carry's joint-space length.
//!
//! The request's inputs are M1's and M2's ([`FeasibilityInput`]); grasps are object-frame point
//! and outward normal, poses `x y z qx qy qz qw`.

use crate::feasibility::{FEATURE_DIM, class_count, encode_heightmap, open_encoder};
use crate::graph::{Graph, Input, Signature};
use crate::{FeasibilityInput, Manifest, ModelError};

/// Poses per ONNX Runtime call: the pairs' hidden layers take G x N x 128 floats (32 grasps x
/// 2048 poses: 32 MB).
const POSES_PER_CALL: usize = 2048;

const F: i64 = FEATURE_DIM as i64;
const PAIR_INPUTS: &[(&str, &[i64])] = &[
    ("feature", &[1, F]),
    ("class_onehot", &[1, -1]),
    ("object_pose", &[1, 7]),
    ("grasp", &[-1, 6]),
    ("q", &[-1, 7]),
];

/// An encoder and a pairs graph opened under one name.
struct Net {
    name: String,
    encoder: Graph,
    pairs: Graph,
    num_classes: usize,
}

impl Net {
    fn open(manifest: &Manifest, name: &str, outputs: Signature, threads: usize) -> Result<Self, ModelError> {
        let encoder = open_encoder(manifest, name, threads)?;
        let pairs = Graph::open(manifest, name, &outputs, threads)?;
        Ok(Net { name: name.to_string(), encoder, pairs, num_classes: class_count(manifest, name)? })
    }

    /// The pairs graph's outputs for `grasps` x `q`, in calls of at most [`POSES_PER_CALL`]
    /// poses: per output, one vector per call.
    fn run(
        &mut self,
        input: &FeasibilityInput,
        grasps: &[[f32; 6]],
        q: &[[f32; 7]],
    ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
        if input.feature.len() != FEATURE_DIM || input.class_index >= self.num_classes || grasps.is_empty() {
            return Err(ModelError::Input(format!(
                "{}: feature of {} values (expected {FEATURE_DIM}), class {} of {}, {} grasps",
                self.name,
                input.feature.len(),
                input.class_index,
                self.num_classes,
                grasps.len()
            )));
        }
        let mut onehot = vec![0.0; self.num_classes];
        onehot[input.class_index] = 1.0;
        let g: Vec<f32> = grasps.iter().flatten().copied().collect();
        let mut calls = Vec::new();
        for chunk in q.chunks(POSES_PER_CALL) {
            let qq: Vec<f32> = chunk.iter().flatten().copied().collect();
            let out = self.pairs.run(&[
                Input::F32(vec![1, F], &input.feature),
                Input::F32(vec![1, self.num_classes as i64], &onehot),
                Input::F32(vec![1, 7], &input.object_pose),
                Input::F32(vec![grasps.len() as i64, 6], &g),
                Input::F32(vec![chunk.len() as i64, 7], &qq),
            ])?;
            calls.push(out.into_iter().map(|(_, d)| d).collect());
        }
        Ok(calls)
    }
}

/// ReorientBot's stage-1 network.
pub struct Pickable(Net);

impl Pickable {
    /// Opens `rb_pickable_encoder` and `rb_pickable`.
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, ModelError> {
        let outputs = Signature { inputs: PAIR_INPUTS, outputs: &[("mean_score", &[-1])] };
        Ok(Pickable(Net::open(manifest, "rb_pickable", outputs, threads)?))
    }

    /// The encoder's feature of a 128 x 128 heightmap (metres; NaN = unobserved).
    pub fn encode(&mut self, heightmap: &[f32]) -> Result<Vec<f32>, ModelError> {
        encode_heightmap(&mut self.0.encoder, &self.0.name, heightmap)
    }

    /// Per pose of `q`, the probability that a place grasp of `grasps` reaches the object
    /// settled there, averaged over the grasps.
    pub fn mean_score(
        &mut self,
        input: &FeasibilityInput,
        grasps: &[[f32; 6]],
        q: &[[f32; 7]],
    ) -> Result<Vec<f32>, ModelError> {
        let calls = self.0.run(input, grasps, q)?;
        let scores: Vec<f32> = calls.into_iter().flat_map(|mut c| c.swap_remove(0)).collect();
        if scores.len() != q.len() {
            return Err(ModelError::Input(format!(
                "{}: {} scores for {} poses",
                self.0.name,
                scores.len(),
                q.len()
            )));
        }
        Ok(scores)
    }
}

/// What [`Reorientable`] says of a pick grasp and a pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reorientability {
    /// Probabilities: graspable, placable, reorientable.
    pub heads: [f32; 3],
    /// The carry's predicted joint-space length, rad.
    pub length: f32,
}

impl Reorientability {
    /// The three heads multiplied: ReorientBot's stage-2 score.
    pub fn product(&self) -> f32 {
        self.heads.iter().product()
    }
}

/// ReorientBot's stage-2 network.
pub struct Reorientable(Net);

impl Reorientable {
    /// Opens `rb_reorientable_encoder` and `rb_reorientable`.
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, ModelError> {
        let outputs =
            Signature { inputs: PAIR_INPUTS, outputs: &[("heads", &[-1, -1, 3]), ("length", &[-1, -1])] };
        Ok(Reorientable(Net::open(manifest, "rb_reorientable", outputs, threads)?))
    }

    /// The encoder's feature of a 128 x 128 heightmap (metres; NaN = unobserved).
    pub fn encode(&mut self, heightmap: &[f32]) -> Result<Vec<f32>, ModelError> {
        encode_heightmap(&mut self.0.encoder, &self.0.name, heightmap)
    }

    /// Every pick grasp of `grasps` with every pose of `q`: grasp-major, `grasps.len()` rows of
    /// `q.len()`.
    pub fn score(
        &mut self,
        input: &FeasibilityInput,
        grasps: &[[f32; 6]],
        q: &[[f32; 7]],
    ) -> Result<Vec<Reorientability>, ModelError> {
        let (g, n) = (grasps.len(), q.len());
        let calls = self.0.run(input, grasps, q)?;
        let mut out = vec![Reorientability { heads: [0.0; 3], length: 0.0 }; g * n];
        let mut start = 0;
        for call in &calls {
            let (heads, length) = (&call[0], &call[1]);
            let m = length.len() / g.max(1);
            if heads.len() != 3 * g * m || start + m > n {
                return Err(ModelError::Input(format!(
                    "{}: {} head values and {} lengths for {g} grasps",
                    self.0.name,
                    heads.len(),
                    length.len()
                )));
            }
            for i in 0..g {
                for j in 0..m {
                    let k = i * m + j;
                    out[i * n + start + j] = Reorientability {
                        heads: [heads[3 * k], heads[3 * k + 1], heads[3 * k + 2]],
                        length: length[k],
                    };
                }
            }
            start += m;
        }
        if start != n {
            return Err(ModelError::Input(format!("{}: {start} poses scored of {n}", self.0.name)));
        }
        Ok(out)
    }
}
