//! NumPy `.npy` arrays (format 1.0) and `.npz` archives of them.
//!
//! `.npy`: the magic `\x93NUMPY`, version `1 0`, a little-endian u16 header length, a Python
//! dict literal `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }` padded with spaces
//! and a newline to a multiple of 64 bytes, then the raw little-endian data in C order.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use crate::DatasetError;

/// Element types the data set uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `|u1`
    U8,
    /// `<i4`
    I32,
    /// `<u8`
    U64,
    /// `<f4`
    F32,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::U8 => "|u1",
            Dtype::I32 => "<i4",
            Dtype::U64 => "<u8",
            Dtype::F32 => "<f4",
        }
    }

    fn size(self) -> usize {
        match self {
            Dtype::U8 => 1,
            Dtype::I32 | Dtype::F32 => 4,
            Dtype::U64 => 8,
        }
    }

    fn from_descr(d: &str) -> Option<Self> {
        [Dtype::U8, Dtype::I32, Dtype::U64, Dtype::F32].into_iter().find(|t| t.descr() == d)
    }
}

/// An n-dimensional array: shape, element type and little-endian bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// Element type.
    pub dtype: Dtype,
    /// Shape (C order).
    pub shape: Vec<usize>,
    /// Raw little-endian data.
    pub data: Vec<u8>,
}

impl Array {
    /// From `f32` values.
    pub fn f32(shape: Vec<usize>, values: Vec<f32>) -> Self {
        Self { dtype: Dtype::F32, shape, data: values.iter().flat_map(|v| v.to_le_bytes()).collect() }
    }

    /// From `u8` values.
    pub fn u8(shape: Vec<usize>, values: Vec<u8>) -> Self {
        Self { dtype: Dtype::U8, shape, data: values }
    }

    /// From `i32` values.
    pub fn i32(shape: Vec<usize>, values: Vec<i32>) -> Self {
        Self { dtype: Dtype::I32, shape, data: values.iter().flat_map(|v| v.to_le_bytes()).collect() }
    }

    /// From `u64` values.
    pub fn u64(shape: Vec<usize>, values: Vec<u64>) -> Self {
        Self { dtype: Dtype::U64, shape, data: values.iter().flat_map(|v| v.to_le_bytes()).collect() }
    }

    /// Number of elements the shape calls for.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as `f32` (for `F32` arrays).
    pub fn as_f32(&self) -> Option<Vec<f32>> {
        (self.dtype == Dtype::F32).then(|| {
            self.data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        })
    }

    fn check(&self, name: &str) -> Result<(), DatasetError> {
        let got = self.data.len() / self.dtype.size();
        if got != self.len() || !self.data.len().is_multiple_of(self.dtype.size()) {
            return Err(DatasetError::Shape {
                name: name.to_string(),
                shape: self.shape.clone(),
                expected: self.len(),
                got,
            });
        }
        Ok(())
    }

    /// The `.npy` bytes.
    pub fn to_npy(&self) -> Vec<u8> {
        let shape = match self.shape.len() {
            1 => format!("({},)", self.shape[0]),
            _ => format!("({})", self.shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
        };
        let mut header =
            format!("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", self.dtype.descr(), shape);
        // magic (6) + version (2) + length (2) + header + '\n', padded to 64.
        let total = 10 + header.len() + 1;
        header.push_str(&" ".repeat((64 - total % 64) % 64));
        header.push('\n');
        let mut out = Vec::with_capacity(10 + header.len() + self.data.len());
        out.extend_from_slice(b"\x93NUMPY\x01\x00");
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&self.data);
        out
    }

    /// Parses `.npy` bytes (the subset this module writes).
    pub fn from_npy(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" || bytes[6] != 1 {
            return Err("not a version 1 .npy array".into());
        }
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        let header = std::str::from_utf8(bytes.get(10..10 + hlen).ok_or("truncated header")?)
            .map_err(|e| e.to_string())?;
        let field = |key: &str| -> Result<&str, String> {
            let start = header.find(key).ok_or(format!("header has no {key}"))? + key.len();
            Ok(header[start..].trim_start_matches([':', ' ', '\'']))
        };
        let descr = field("'descr'")?;
        let descr = &descr[..descr.find('\'').ok_or("bad descr")?];
        let dtype = Dtype::from_descr(descr).ok_or(format!("unsupported dtype {descr}"))?;
        if field("'fortran_order'")?.starts_with("True") {
            return Err("Fortran-order arrays are not supported".into());
        }
        let shape_text = field("'shape'")?;
        let shape_text = &shape_text
            [shape_text.find('(').ok_or("bad shape")? + 1..shape_text.find(')').ok_or("bad shape")?];
        let shape = shape_text
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<usize>().map_err(|e| format!("bad dimension {s:?}: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        let data = bytes[10 + hlen..].to_vec();
        let a = Array { dtype, shape, data };
        if a.data.len() != a.len() * dtype.size() {
            return Err(format!(
                "data holds {} bytes, shape {:?} needs {}",
                a.data.len(),
                a.shape,
                a.len() * dtype.size()
            ));
        }
        Ok(a)
    }
}

/// Writes an `.npz` archive to a temporary file and renames it into place on [`finish`].
///
/// [`finish`]: NpzWriter::finish
pub struct NpzWriter {
    zip: zip::ZipWriter<BufWriter<File>>,
    path: PathBuf,
    tmp: PathBuf,
}

impl NpzWriter {
    /// Starts `path` (written as `path.tmp` until finished).
    pub fn create(path: &Path) -> Result<Self, DatasetError> {
        let tmp = path.with_extension("npz.tmp");
        let file = File::create(&tmp).map_err(|source| DatasetError::Io { path: tmp.clone(), source })?;
        Ok(Self { zip: zip::ZipWriter::new(BufWriter::new(file)), path: path.to_path_buf(), tmp })
    }

    /// Adds `name.npy`.
    pub fn add(&mut self, name: &str, array: &Array) -> Result<(), DatasetError> {
        array.check(name)?;
        // A fixed timestamp (1980-01-01) keeps a shard's bytes a function of its contents alone.
        let options = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .large_file(true);
        let corrupt = |e: zip::result::ZipError| DatasetError::Corrupt {
            path: self.tmp.clone(),
            message: e.to_string(),
        };
        self.zip.start_file(format!("{name}.npy"), options).map_err(corrupt)?;
        self.zip
            .write_all(&array.to_npy())
            .map_err(|source| DatasetError::Io { path: self.tmp.clone(), source })
    }

    /// Completes the archive and moves it to its final name.
    pub fn finish(self) -> Result<PathBuf, DatasetError> {
        let tmp = self.tmp.clone();
        let writer = self
            .zip
            .finish()
            .map_err(|e| DatasetError::Corrupt { path: tmp.clone(), message: e.to_string() })?;
        writer.into_inner().map_err(|e| DatasetError::Io { path: tmp.clone(), source: e.into_error() })?;
        std::fs::rename(&tmp, &self.path)
            .map_err(|source| DatasetError::Io { path: self.path.clone(), source })?;
        Ok(self.path)
    }
}

/// Reads every array of an `.npz` archive.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, Array>, DatasetError> {
    let corrupt = |message: String| DatasetError::Corrupt { path: path.to_path_buf(), message };
    let file = File::open(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
    let mut archive =
        zip::ZipArchive::new(file).map_err(|e| corrupt(format!("not a complete npz archive: {e}")))?;
    let mut out = BTreeMap::new();
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(|e| corrupt(e.to_string()))?;
        let name = entry.name().map_err(|e| corrupt(e.to_string()))?.trim_end_matches(".npy").to_string();
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).map_err(|e| corrupt(format!("{name}: {e}")))?;
        out.insert(name.clone(), Array::from_npy(&bytes).map_err(|m| corrupt(format!("{name}: {m}")))?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_64_byte_aligned_and_round_trips() {
        for a in [
            Array::f32(vec![2, 3], vec![0.5; 6]),
            Array::u8(vec![7], vec![1, 2, 3, 4, 5, 6, 7]),
            Array::u64(vec![1, 1, 2], vec![u64::MAX, 3]),
            Array::i32(vec![0], vec![]),
        ] {
            let bytes = a.to_npy();
            let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
            assert_eq!((10 + hlen) % 64, 0);
            assert_eq!(Array::from_npy(&bytes).unwrap(), a);
        }
    }

    #[test]
    fn shape_mismatch_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = NpzWriter::create(&dir.path().join("x.npz")).unwrap();
        let err = w.add("bad", &Array::f32(vec![2, 2], vec![1.0; 3])).unwrap_err();
        assert!(err.to_string().contains("shape [2, 2] holds 4 elements, 3 given"), "{err}");
    }

    #[test]
    fn truncated_archives_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.npz");
        let mut w = NpzWriter::create(&path).unwrap();
        w.add("x", &Array::f32(vec![100], vec![1.0; 100])).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_npz(&path).unwrap_err().to_string();
        assert!(err.contains("t.npz") && err.contains("not a complete npz archive"), "{err}");
        let err = read_npz(&dir.path().join("missing.npz")).unwrap_err().to_string();
        assert!(err.contains("missing.npz"), "{err}");
    }
}
