//! One ONNX graph: opened through the manifest, checked against the code's expectations, run.

use std::path::PathBuf;

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::{TensorRef, ValueType};

use crate::manifest::{Manifest, ModelEntry, TensorSpec};
use crate::{ModelError, runtime};

/// What the code feeds and reads: names in order and shapes (-1 = any size).
#[derive(Debug, Clone, Copy)]
pub struct Signature {
    pub inputs: &'static [(&'static str, &'static [i64])],
    pub outputs: &'static [(&'static str, &'static [i64])],
}

/// One input tensor: shape and data.
pub enum Input<'a> {
    F32(Vec<i64>, &'a [f32]),
    I64(Vec<i64>, &'a [i64]),
}

/// One output: shape and data.
pub type Output = (Vec<i64>, Vec<f32>);

/// An open, checked ONNX Runtime session.
pub struct Graph {
    session: Session,
    pub entry: ModelEntry,
    pub path: PathBuf,
}

fn dims_match(expected: &[i64], actual: &[i64]) -> bool {
    expected.len() == actual.len() && expected.iter().zip(actual).all(|(e, a)| *e == -1 || e == a)
}

fn check_specs(
    path: &std::path::Path,
    what: &str,
    expected: &[(&str, &[i64])],
    listed: &[TensorSpec],
) -> Result<(), ModelError> {
    let names: Vec<&str> = listed.iter().map(|s| s.name.as_str()).collect();
    let want: Vec<&str> = expected.iter().map(|(n, _)| *n).collect();
    if names != want {
        return Err(ModelError::Signature {
            path: path.to_path_buf(),
            message: format!("{what} are {names:?} in the manifest, the code expects {want:?}"),
        });
    }
    for ((name, shape), spec) in expected.iter().zip(listed) {
        if !dims_match(shape, &spec.shape) || spec.dtype.is_empty() {
            return Err(ModelError::Signature {
                path: path.to_path_buf(),
                message: format!(
                    "{what} {name:?} has shape {:?} in the manifest, the code expects {shape:?}",
                    spec.shape
                ),
            });
        }
    }
    Ok(())
}

impl Graph {
    /// Opens the manifest's model `name`: hash checked, the manifest's inputs and outputs checked
    /// against `signature`, and the graph's own against the manifest's.
    pub fn open(
        manifest: &Manifest,
        name: &str,
        signature: &Signature,
        threads: usize,
    ) -> Result<Self, ModelError> {
        let entry = manifest.entry(name)?.clone();
        let path = manifest.verified_file(&entry)?;
        check_specs(&path, "inputs", signature.inputs, &entry.inputs)?;
        check_specs(&path, "outputs", signature.outputs, &entry.outputs)?;
        let env = runtime::environment()?;
        let run_err = |e: ort::Error| ModelError::Run { path: path.clone(), message: e.to_string() };
        let session = Session::builder(env)
            .map_err(run_err)?
            .with_intra_threads(threads.max(1))
            .map_err(|e| run_err(e.into()))?
            .with_inter_threads(1)
            .map_err(|e| run_err(e.into()))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| run_err(e.into()))?
            .commit_from_file(&path)
            .map_err(run_err)?;
        let graph = Graph { session, entry, path };
        graph.check_session()?;
        Ok(graph)
    }

    /// The graph's declared inputs and outputs equal the manifest's (names, ranks, fixed sizes).
    fn check_session(&self) -> Result<(), ModelError> {
        let outlets = |o: &[ort::value::Outlet]| -> Vec<(String, Vec<i64>)> {
            o.iter()
                .map(|o| {
                    let shape = match o.dtype() {
                        ValueType::Tensor { shape, .. } => shape.to_vec(),
                        _ => Vec::new(),
                    };
                    (o.name().to_string(), shape)
                })
                .collect()
        };
        for (what, actual, listed) in [
            ("inputs", outlets(self.session.inputs()), &self.entry.inputs),
            ("outputs", outlets(self.session.outputs()), &self.entry.outputs),
        ] {
            let ok = actual.len() == listed.len()
                && actual.iter().zip(listed.iter()).all(|((n, s), spec)| {
                    *n == spec.name
                        && s.len() == spec.shape.len()
                        && s.iter().zip(&spec.shape).all(|(a, m)| (*a == -1 && *m == -1) || a == m)
                });
            if !ok {
                return Err(ModelError::Signature {
                    path: self.path.clone(),
                    message: format!("the graph's {what} {actual:?} differ from the manifest's {listed:?}"),
                });
            }
        }
        Ok(())
    }

    /// Runs the graph on `inputs` (in the signature's order) and returns every output as
    /// (shape, f32 data), in the manifest's order.
    pub fn run(&mut self, inputs: &[Input<'_>]) -> Result<Vec<Output>, ModelError> {
        if inputs.len() != self.entry.inputs.len() {
            return Err(ModelError::Input(format!(
                "{}: {} inputs given, the graph takes {}",
                self.path.display(),
                inputs.len(),
                self.entry.inputs.len()
            )));
        }
        let path = self.path.clone();
        let run_err = |e: ort::Error| ModelError::Run { path: path.clone(), message: e.to_string() };
        let mut values = Vec::with_capacity(inputs.len());
        for (input, spec) in inputs.iter().zip(&self.entry.inputs) {
            let shape = match input {
                Input::F32(s, _) | Input::I64(s, _) => s,
            };
            if !dims_match(&spec.shape, shape) {
                return Err(ModelError::Input(format!(
                    "{}: input {:?} has shape {shape:?}, the graph takes {:?}",
                    self.path.display(),
                    spec.name,
                    spec.shape
                )));
            }
            let value: ort::session::SessionInputValue<'_> = match input {
                Input::F32(s, d) => TensorRef::from_array_view((s.clone(), *d)).map_err(run_err)?.into(),
                Input::I64(s, d) => TensorRef::from_array_view((s.clone(), *d)).map_err(run_err)?.into(),
            };
            values.push((std::borrow::Cow::from(spec.name.clone()), value));
        }
        let outputs = self.session.run(values).map_err(run_err)?;
        let mut out = Vec::with_capacity(self.entry.outputs.len());
        for spec in &self.entry.outputs {
            let value = outputs.get(spec.name.as_str()).ok_or_else(|| ModelError::Run {
                path: path.clone(),
                message: format!("no output {:?}", spec.name),
            })?;
            let (shape, data) = value.try_extract_tensor::<f32>().map_err(run_err)?;
            out.push((shape.to_vec(), data.to_vec()));
        }
        Ok(out)
    }
}
