//! The frozen sentence encoder: `tokenizer.json` + all-MiniLM-L6-v2 with mean pooling.

use std::path::PathBuf;

use sha2::{Digest, Sha256};

use crate::graph::{Graph, Input, Signature};
use crate::{Manifest, ModelError};

/// Sentence embedding size (unit norm).
pub const EMBED_DIM: usize = 384;
/// Longest token sequence (the encoder's training length); longer sentences are truncated.
const MAX_LENGTH: usize = 128;

const SIGNATURE: Signature = Signature {
    inputs: &[("input_ids", &[-1, -1]), ("attention_mask", &[-1, -1])],
    outputs: &[("embedding", &[-1, EMBED_DIM as i64])],
};

/// Tokenizer and encoder. `embed` gives what `training/reorient_train/text_encoder.py` gives.
pub struct TextEncoder {
    tokenizer: tokenizers::Tokenizer,
    graph: Graph,
    pub tokenizer_path: PathBuf,
}

impl TextEncoder {
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, ModelError> {
        let graph = Graph::open(manifest, "text_encoder", &SIGNATURE, threads)?;
        let meta = manifest.metadata(&graph.entry)?;
        let file = meta["tokenizer"]["file"].as_str().unwrap_or("tokenizer.json");
        let path = manifest.dir.join(file);
        let tok_err = |message: String| ModelError::Tokenizer { path: path.clone(), message };
        let bytes = std::fs::read(&path).map_err(|e| tok_err(e.to_string()))?;
        if let Some(expected) = meta["files"][file]["sha256"].as_str() {
            let actual: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
            if actual != expected {
                return Err(ModelError::HashMismatch {
                    path: path.clone(),
                    expected: expected.into(),
                    actual,
                });
            }
        }
        let mut tokenizer = tokenizers::Tokenizer::from_bytes(&bytes).map_err(|e| tok_err(e.to_string()))?;
        // The file turns on fixed padding to 128; one sentence at a time needs none.
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(tokenizers::TruncationParams {
                max_length: MAX_LENGTH,
                ..Default::default()
            }))
            .map_err(|e| tok_err(e.to_string()))?;
        Ok(TextEncoder { tokenizer, graph, tokenizer_path: path })
    }

    /// Token ids of `sentence` (with the special tokens).
    pub fn tokenize(&self, sentence: &str) -> Result<Vec<i64>, ModelError> {
        let enc = self.tokenizer.encode(sentence, true).map_err(|e| ModelError::Tokenizer {
            path: self.tokenizer_path.clone(),
            message: e.to_string(),
        })?;
        Ok(enc.get_ids().iter().map(|&i| i64::from(i)).collect())
    }

    /// The unit-norm embedding of one sentence.
    pub fn embed(&mut self, sentence: &str) -> Result<Vec<f32>, ModelError> {
        Ok(self.embed_batch(&[sentence])?.pop().unwrap_or_default())
    }

    /// The embeddings of `sentences` in one call, each as [`TextEncoder::embed`] gives it: the
    /// shorter ones padded, and the padding masked out of the pooling.
    pub fn embed_batch<S: AsRef<str>>(&mut self, sentences: &[S]) -> Result<Vec<Vec<f32>>, ModelError> {
        if sentences.is_empty() {
            return Ok(Vec::new());
        }
        let tokens: Vec<Vec<i64>> =
            sentences.iter().map(|s| self.tokenize(s.as_ref())).collect::<Result<_, _>>()?;
        let width = tokens.iter().map(Vec::len).max().unwrap_or(0);
        let (mut ids, mut mask) = (Vec::new(), Vec::new());
        for t in &tokens {
            ids.extend(t.iter().copied().chain(std::iter::repeat_n(0, width - t.len())));
            mask.extend(std::iter::repeat_n(1i64, t.len()).chain(std::iter::repeat_n(0, width - t.len())));
        }
        let shape = vec![tokens.len() as i64, width as i64];
        let out = self.graph.run(&[Input::I64(shape.clone(), &ids), Input::I64(shape, &mask)])?;
        let flat = out.into_iter().next().map(|(_, d)| d).unwrap_or_default();
        if flat.len() != tokens.len() * EMBED_DIM {
            return Err(ModelError::Input(format!(
                "text encoder gave {} values for {} sentences of {EMBED_DIM}",
                flat.len(),
                tokens.len()
            )));
        }
        Ok(flat.chunks(EMBED_DIM).map(<[f32]>::to_vec).collect())
    }
}
