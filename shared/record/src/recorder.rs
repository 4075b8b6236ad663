//! The caller's side of a recording: validate, count, and hand messages to the writer thread.
//!
//! The queue is bounded and `record` blocks when it is full: a recorder that drops messages
//! under load (rosbag2's known weakness) cannot back a byte-for-byte replay. The writer runs at
//! the graph's own priority: a recorder starved of CPU while the cores are busy loses the very
//! runs that most need a record.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::Sender;
use msgs::Topic;

use crate::layout::index;
use crate::writer::Out;
use crate::{Counts, Error, Kind, Message, Result};

/// How to record.
#[derive(Clone, Debug)]
pub struct RecorderOptions {
    pub kind: Kind,
    /// Also write the Foxglove view channels (converted on the writer thread).
    pub foxglove: bool,
    /// Capacity of the queue to the writer thread, in messages (at least 1).
    pub queue: usize,
    /// Extra key/values of the `reorient` metadata record (planner, launch file, seed base...).
    /// `kind` and `schema_version` are this crate's and may not be given.
    pub metadata: Vec<(String, String)>,
    /// Close the open chunk and flush the file at least this often while messages wait to be
    /// written (and after every outcome): what a killed recorder can lose.
    pub flush_every: Duration,
}

impl Default for RecorderOptions {
    /// A run with Foxglove views and a queue of 64 messages (34 MB of frames at most).
    fn default() -> Self {
        RecorderOptions {
            kind: Kind::Run,
            foxglove: true,
            queue: 64,
            metadata: Vec::new(),
            flush_every: Duration::from_secs(1),
        }
    }
}

/// An MCAP file being written by its own thread.
///
/// Dropping a recorder without [`Recorder::finish`] still finishes the file (it waits for the
/// writer thread); only a killed process leaves a truncated one, which [`crate::read`] recovers.
pub struct Recorder {
    path: PathBuf,
    tx: Option<Sender<Message>>,
    thread: Option<JoinHandle<Result<Counts>>>,
    received: [u64; Topic::ALL.len()],
}

impl Recorder {
    /// Creates `path` (replacing any file there) and starts the writer thread.
    pub fn create(path: impl AsRef<Path>, options: RecorderOptions) -> Result<Recorder> {
        let path = path.as_ref().to_path_buf();
        if let Some((key, _)) = options.metadata.iter().find(|(k, _)| k == "kind" || k == "schema_version") {
            let why = "is set by the recorder, not the caller".to_string();
            return Err(Error::Metadata { path, key: key.clone(), why });
        }
        let out = Out::create(path.clone(), options.kind, options.foxglove, &options.metadata)?;
        let (tx, rx) = crossbeam_channel::bounded(options.queue.max(1));
        let flush_every = options.flush_every;
        let thread = std::thread::Builder::new()
            .name("record-writer".into())
            .spawn(move || out.run(rx, flush_every))
            .map_err(|source| Error::Io { path: path.clone(), source })?;
        Ok(Recorder { path, tx: Some(tx), thread: Some(thread), received: [0; Topic::ALL.len()] })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Queues one message, blocking while the queue is full. A message whose bytes are not a
    /// whole message of its topic in this schema version is refused; if the writer thread has
    /// failed, its error is returned.
    pub fn record(&mut self, msg: Message) -> Result<()> {
        msg.validate().map_err(|source| Error::Invalid { path: self.path.clone(), source })?;
        let topic = msg.topic;
        let Some(tx) = &self.tx else {
            return Err(self.gone("failed earlier (its error was returned then)"));
        };
        if tx.send(msg).is_err() {
            // The receiver only goes away when the writer thread ends, and it ends early only
            // on an error.
            return Err(self.writer_error());
        }
        self.received[index(topic)] += 1;
        Ok(())
    }

    /// Writes what is queued and the MCAP summary, joins the writer thread and returns the
    /// counts; an error if the writer failed or wrote fewer messages than it was given.
    pub fn finish(mut self) -> Result<Counts> {
        drop(self.tx.take());
        let Some(thread) = self.thread.take() else {
            return Err(self.gone("failed earlier (its error was returned then)"));
        };
        let mut counts = thread.join().map_err(|_| self.gone("panicked"))??;
        for topic in Topic::ALL {
            counts.get_mut(topic).received = self.received[index(topic)];
        }
        if !counts.complete() {
            return Err(Error::Lost { path: self.path.clone(), counts: Box::new(counts) });
        }
        Ok(counts)
    }

    /// The writer thread's own error, after it ended early.
    fn writer_error(&mut self) -> Error {
        self.tx = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            Some(Ok(Ok(_))) => self.gone("stopped without an error"),
            Some(Err(_)) => self.gone("panicked"),
            None => self.gone("failed earlier (its error was returned then)"),
        }
    }

    fn gone(&self, what: &'static str) -> Error {
        Error::WriterGone { path: self.path.clone(), what }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(thread) = self.thread.take() {
            // Nobody is left to hear an error; the file is as complete as the writer made it.
            let _ = thread.join();
        }
    }
}
