//! The scene-task network: RGB-D + sentence embedding -> Phi and the task heads.

use crate::graph::{Graph, Input, Signature};
use crate::text::EMBED_DIM;
use crate::{Manifest, ModelError};

pub const IMAGE_WIDTH: usize = 320;
pub const IMAGE_HEIGHT: usize = 240;
/// Phi: 15 x 20 image tokens and one language token, 64 wide.
pub const PHI_TOKENS: usize = 301;
pub const PHI_DIM: usize = 64;
pub const NUM_LEVELS: usize = 3;
pub const NUM_FACES: usize = 4;

// Input normalisation, as `training/reorient_train/scene_task.py::make_image`.
const RGB_MEAN: f32 = 0.5;
const RGB_STD: f32 = 0.25;
const DEPTH_MEAN: f32 = 0.5;
const DEPTH_STD: f32 = 0.1;

const W: i64 = IMAGE_WIDTH as i64;
const H: i64 = IMAGE_HEIGHT as i64;

/// One pass's outputs (logits unnormalised).
#[derive(Debug, Clone)]
pub struct SceneTaskOutput {
    /// [301 * 64], row-major.
    pub phi: Vec<f32>,
    /// [240 * 320]; > 0 = target pixel.
    pub mask_logits: Vec<f32>,
    pub class_logits: Vec<f32>,
    /// bottom, middle, top
    pub level_logits: Vec<f32>,
    /// front, back, left, right
    pub face_logits: Vec<f32>,
}

pub struct SceneTask {
    graph: Graph,
    num_classes: usize,
    image: Vec<f32>,
}

impl SceneTask {
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, ModelError> {
        let entry = manifest.entry("scene_task")?;
        let num_classes = entry
            .outputs
            .iter()
            .find(|o| o.name == "class_logits")
            .and_then(|o| o.shape.get(1).copied())
            .filter(|&n| n > 0)
            .ok_or_else(|| ModelError::Signature {
                path: manifest.dir.join(&entry.file),
                message: "class_logits has no fixed class count in the manifest".into(),
            })?;
        // The class count is the one data-dependent size; everything else is fixed by the code.
        let signature = Signature {
            inputs: &[("image", &[1, 4, H, W]), ("text_embedding", &[1, EMBED_DIM as i64])],
            outputs: &[
                ("phi", &[1, PHI_TOKENS as i64, PHI_DIM as i64]),
                ("mask_logits", &[1, H, W]),
                ("class_logits", &[1, -1]),
                ("level_logits", &[1, NUM_LEVELS as i64]),
                ("face_logits", &[1, NUM_FACES as i64]),
            ],
        };
        let graph = Graph::open(manifest, "scene_task", &signature, threads)?;
        Ok(SceneTask {
            graph,
            num_classes: num_classes as usize,
            image: vec![0.0; 4 * IMAGE_WIDTH * IMAGE_HEIGHT],
        })
    }

    pub fn num_classes(&self) -> usize {
        self.num_classes
    }

    /// Runs the network on an RGB (interleaved u8) + z-depth (metres, 0 or non-finite = no
    /// return) frame of 320 x 240 and a sentence embedding.
    pub fn run(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        embedding: &[f32],
    ) -> Result<SceneTaskOutput, ModelError> {
        let n = IMAGE_WIDTH * IMAGE_HEIGHT;
        if rgb.len() != 3 * n || depth.len() != n || embedding.len() != EMBED_DIM {
            return Err(ModelError::Input(format!(
                "scene-task input sizes rgb {}, depth {}, embedding {}: expected {}, {}, {}",
                rgb.len(),
                depth.len(),
                embedding.len(),
                3 * n,
                n,
                EMBED_DIM
            )));
        }
        for i in 0..n {
            for c in 0..3 {
                self.image[c * n + i] = (f32::from(rgb[3 * i + c]) / 255.0 - RGB_MEAN) / RGB_STD;
            }
            // Exactly as training: non-finite -> the mean; 0 ("no return") stays 0.
            let d = depth[i];
            let d = if d.is_finite() { d } else { DEPTH_MEAN };
            self.image[3 * n + i] = (d - DEPTH_MEAN) / DEPTH_STD;
        }
        let out = self.graph.run(&[
            Input::F32(vec![1, 4, H, W], &self.image),
            Input::F32(vec![1, EMBED_DIM as i64], embedding),
        ])?;
        let mut it = out.into_iter().map(|(_, d)| d);
        let mut next = || it.next().unwrap_or_default();
        Ok(SceneTaskOutput {
            phi: next(),
            mask_logits: next(),
            class_logits: next(),
            level_logits: next(),
            face_logits: next(),
        })
    }
}
