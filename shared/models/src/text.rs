//! The frozen sentence encoder: `tokenizer.json` + all-MiniLM-L6-v2 with mean pooling.

use std::collections::HashMap;
use std::path::PathBuf;

use sha2::{Digest, Sha256};

use crate::graph::{Graph, Input, Signature};
use crate::{Manifest, ModelError};

/// Sentence embedding size (unit norm).
pub const EMBED_DIM: usize = 384;
/// Longest token sequence (the encoder's training length); longer sentences are truncated.
const MAX_LENGTH: usize = 128;
/// Most embeddings the encoder keeps (1.5 kB each).
const MEMO_SENTENCES: usize = 16_384;

const SIGNATURE: Signature = Signature {
    inputs: &[("input_ids", &[-1, -1]), ("attention_mask", &[-1, -1])],
    outputs: &[("embedding", &[-1, EMBED_DIM as i64])],
};

/// Sentences being embedded on another thread ([`TextEncoder::warm_up`]). Dropped, it stops
/// the thread after its current sentence and waits for it: a process must not exit while that
/// thread is inside ONNX Runtime.
pub struct Warming {
    handle: Option<std::thread::JoinHandle<Result<(Embedded, TextEncoder), ModelError>>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Drop for Warming {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Sentences and their embeddings.
type Embedded = Vec<(String, Vec<f32>)>;

/// Tokenizer and encoder. `embed` gives what `training/reorient_train/text_encoder.py` gives.
pub struct TextEncoder {
    tokenizer: tokenizers::Tokenizer,
    graph: Graph,
    pub tokenizer_path: PathBuf,
    /// Every sentence embedded so far (up to [`MEMO_SENTENCES`]), and its embedding.
    memo: HashMap<String, Vec<f32>>,
    /// The warm-up's encoder, kept: [`TextEncoder::embed_each`] encodes half of the sentences
    /// it has not seen on it, on the other core.
    twin: Option<Box<TextEncoder>>,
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
        Ok(TextEncoder { tokenizer, graph, tokenizer_path: path, memo: HashMap::new(), twin: None })
    }

    /// Token ids of `sentence` (with the special tokens).
    pub fn tokenize(&self, sentence: &str) -> Result<Vec<i64>, ModelError> {
        let enc = self.tokenizer.encode(sentence, true).map_err(|e| ModelError::Tokenizer {
            path: self.tokenizer_path.clone(),
            message: e.to_string(),
        })?;
        Ok(enc.get_ids().iter().map(|&i| i64::from(i)).collect())
    }

    /// The unit-norm embedding of one sentence, encoded alone (no padding): a function of the
    /// sentence only, so the encoder keeps it, and a sentence seen before costs a lookup. The
    /// perception stage reads every instruction as its spans, and a robot's instructions
    /// repeat theirs ("the middle shelf", "face left"). Batching would not be exact: ONNX
    /// Runtime's kernels sum a batch's rows in another order than one row's, so a sentence's
    /// embedding would depend on its company, and a memo on the order sentences came in.
    pub fn embed(&mut self, sentence: &str) -> Result<Vec<f32>, ModelError> {
        if let Some(e) = self.memo.get(sentence) {
            return Ok(e.clone());
        }
        let embedding = self.encode(sentence)?;
        self.remember(sentence, embedding.clone());
        Ok(embedding)
    }

    /// `sentence` encoded alone, without the memo.
    fn encode(&mut self, sentence: &str) -> Result<Vec<f32>, ModelError> {
        let ids = self.tokenize(sentence)?;
        let shape = vec![1, ids.len() as i64];
        let mask = vec![1i64; ids.len()];
        let out = self.graph.run(&[Input::I64(shape.clone(), &ids), Input::I64(shape, &mask)])?;
        let embedding = out.into_iter().next().map(|(_, d)| d).unwrap_or_default();
        if embedding.len() != EMBED_DIM {
            return Err(ModelError::Input(format!(
                "text encoder gave {} values for a sentence embedding of {EMBED_DIM}",
                embedding.len()
            )));
        }
        Ok(embedding)
    }

    fn remember(&mut self, sentence: &str, embedding: Vec<f32>) {
        // Bounded: a process that reads sentences for days keeps the latest ones.
        if self.memo.len() >= MEMO_SENTENCES {
            self.memo.clear();
        }
        self.memo.insert(sentence.to_string(), embedding);
    }

    /// Starts embedding `sentences` on another thread, with a second encoder of the same
    /// manifest and thread count, so exactly as this one would ([`TextEncoder::embed`]'s test
    /// checks encoders against each other bit for bit); [`TextEncoder::take_warm`] takes them
    /// into the memo once done, and keeps that encoder as this one's twin
    /// ([`TextEncoder::embed_each`]). A warm-up only: a failure there leaves the sentences to be
    /// embedded when asked, where the same failure is reported.
    pub fn warm_up(&self, manifest: &Manifest, threads: usize, sentences: Vec<String>) -> Warming {
        let dir = manifest.dir.clone();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stopped = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut other = TextEncoder::open(&Manifest::load(&dir)?, threads)?;
            sentences
                .into_iter()
                .take_while(|_| !stopped.load(std::sync::atomic::Ordering::Relaxed))
                .map(|s| {
                    let e = other.embed(&s)?;
                    Ok((s, e))
                })
                .collect::<Result<Embedded, ModelError>>()
                .map(|embedded| (embedded, other))
        });
        Warming { handle: Some(handle), stop }
    }

    /// Takes `warming`'s embeddings into the memo if it has finished; otherwise gives it back.
    pub fn take_warm(&mut self, warming: Warming) -> Option<Warming> {
        if warming.handle.as_ref().is_some_and(|h| !h.is_finished()) {
            return Some(warming);
        }
        self.finish_warm(warming);
        None
    }

    /// Waits for `warming` to finish and takes its embeddings into the memo and its encoder as
    /// the twin.
    pub fn finish_warm(&mut self, mut warming: Warming) {
        if let Some(Ok(Ok((embedded, mut other)))) = warming.handle.take().map(|h| h.join()) {
            for (sentence, embedding) in embedded {
                self.memo.entry(sentence).or_insert(embedding);
            }
            // Its own memo would only hold what this one now does.
            other.memo.clear();
            self.twin = Some(Box::new(other));
        }
    }

    /// Whether this encoder has a twin to share [`TextEncoder::embed_each`] with.
    pub fn has_twin(&self) -> bool {
        self.twin.is_some()
    }

    /// Takes the twin away (a process whose other core is busy gains nothing from it; a
    /// benchmark compares the two); [`TextEncoder::set_twin`] gives one back.
    pub fn take_twin(&mut self) -> Option<Box<TextEncoder>> {
        self.twin.take()
    }

    /// Makes `twin` (an encoder of the same manifest) this one's twin.
    pub fn set_twin(&mut self, twin: Box<TextEncoder>) {
        self.twin = Some(twin);
    }

    /// Empties the memo: the next call of each sentence encodes it (a benchmark's cold call).
    pub fn forget(&mut self) {
        self.memo.clear();
    }

    /// [`TextEncoder::embed`] of each sentence. With a twin (kept from a warm-up), the
    /// sentences not seen before are encoded half here and half on the twin, on two threads:
    /// each still alone, so each embedding is the one [`TextEncoder::embed`] gives.
    pub fn embed_each<S: AsRef<str>>(&mut self, sentences: &[S]) -> Result<Vec<Vec<f32>>, ModelError> {
        let mut unseen: Vec<&str> = Vec::new();
        for s in sentences.iter().map(AsRef::as_ref) {
            if !self.memo.contains_key(s) && !unseen.contains(&s) {
                unseen.push(s);
            }
        }
        let mut twin = match self.twin.take() {
            Some(twin) if unseen.len() > 1 => twin,
            // Nothing to share: the twin stays for the next sentence.
            kept => {
                self.twin = kept;
                return sentences.iter().map(|s| self.embed(s.as_ref())).collect();
            }
        };
        let (here, there) = unseen.split_at(unseen.len().div_ceil(2));
        let encode_all = |encoder: &mut TextEncoder, of: &[&str]| -> Result<Vec<Vec<f32>>, ModelError> {
            of.iter().map(|s| encoder.encode(s)).collect()
        };
        let (mine, theirs) = std::thread::scope(|scope| {
            let theirs = scope.spawn(|| encode_all(&mut twin, there));
            (encode_all(self, here), theirs.join())
        });
        self.twin = Some(twin);
        let theirs =
            theirs.map_err(|_| ModelError::Input("the twin text encoder's thread panicked".into()))?;
        let new: Vec<(&str, Vec<f32>)> =
            unseen.iter().copied().zip(mine?.into_iter().chain(theirs?)).collect();
        let out = sentences
            .iter()
            .map(|s| {
                let s = s.as_ref();
                let made = new.iter().find(|(n, _)| *n == s).map(|(_, e)| e);
                // Each sentence was in the memo or among those just encoded.
                made.or_else(|| self.memo.get(s))
                    .cloned()
                    .ok_or_else(|| ModelError::Input(format!("no embedding was made for {s:?}")))
            })
            .collect();
        for (sentence, embedding) in new {
            self.remember(sentence, embedding);
        }
        out
    }
}
