//! What can go wrong recording or reading; every variant names the file.

use std::path::{Path, PathBuf};

use msgs::{MsgError, Topic};

/// An error of this crate: the file it concerns first, then what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Opening, creating, reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// The file does not start like an MCAP file.
    // `cause`, not `source`: the message already says it, and a source would print it twice.
    #[error("{}: not an MCAP file ({cause})", path.display())]
    NotMcap { path: PathBuf, cause: mcap::McapError },
    /// The MCAP library refused to write, or found a damaged record (not a tear) while reading.
    #[error("{}: {cause}", path.display())]
    Mcap { path: PathBuf, cause: mcap::McapError },
    /// An MCAP file, but without the `reorient` metadata record.
    #[error("{}: not a reorient recording (no \"reorient\" metadata)", path.display())]
    NotReorient { path: PathBuf },
    /// The `reorient` metadata is there but a key is missing or has a value this build rejects.
    #[error("{}: reorient metadata {key}: {why}", path.display())]
    Metadata { path: PathBuf, key: String, why: String },
    /// The recording speaks another message schema than this build.
    #[error("{}: recorded with message schema version {got}, this build speaks version {expected}", path.display())]
    SchemaVersion { path: PathBuf, got: String, expected: u32 },
    /// A message handed to the recorder, or found in a recording, does not fit its topic.
    #[error("{}: {source}", path.display())]
    Invalid { path: PathBuf, source: MsgError },
    /// A message of a lossless channel in a recording does not decode.
    #[error("{}: {} message {index} of the topic: {source}", path.display(), topic.service_name())]
    Decode { path: PathBuf, topic: Topic, index: usize, source: MsgError },
    /// The writer thread is gone: its own error was returned already, or it panicked.
    #[error("{}: the writer thread {what}", path.display())]
    WriterGone { path: PathBuf, what: &'static str },
    /// `finish` found fewer messages written than received (the table says which topics).
    #[error("{}: messages lost, received != written:\n{counts}", path.display())]
    Lost { path: PathBuf, counts: Box<crate::Counts> },
    /// `read_scene_set` was given a recording that is not a scene set.
    #[error("{}: not a scene set ({found})", path.display())]
    NotSceneSet { path: PathBuf, found: String },
    /// A scene set without any episode.
    #[error("{}: the scene set is empty", path.display())]
    EmptySceneSet { path: PathBuf },
    /// A scene set whose writer did not finish it.
    #[error("{}: the scene set is truncated (its writer did not finish)", path.display())]
    TruncatedSceneSet { path: PathBuf },
    /// A scene-set episode lacks one of frame, prompt and truth.
    #[error("{}: episode {episode} has no {} message", path.display(), topic.service_name())]
    MissingInEpisode { path: PathBuf, episode: u64, topic: Topic },
    /// Two scene-set messages of one topic share an episode id.
    #[error("{}: episode {episode} appears twice ({})", path.display(), topic.service_name())]
    DuplicateEpisode { path: PathBuf, episode: u64, topic: Topic },
    /// A scene-set entry whose three messages carry different episode ids.
    #[error("{}: entry {index} mixes episodes (frame {frame}, prompt {prompt}, truth {truth})", path.display())]
    EpisodeMismatch { path: PathBuf, index: usize, frame: u64, prompt: u64, truth: u64 },
}

/// This crate's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An mcap error about `path`; its I/O errors read as I/O errors ("Broken pipe", not
    /// "I/O error from writing").
    pub(crate) fn mcap(path: &Path, source: mcap::McapError) -> Error {
        match source {
            mcap::McapError::Io(source) => Error::Io { path: path.to_path_buf(), source },
            cause => Error::Mcap { path: path.to_path_buf(), cause },
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn errors_cross_threads_and_fit_anyhow() {
        // The writer thread returns them through a JoinHandle; binaries wrap them in anyhow.
        fn is<T: Send + Sync + 'static>() {}
        is::<super::Error>();
    }
}
