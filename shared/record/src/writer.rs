//! The writer thread's side: the MCAP file, its channels, and the Foxglove conversions.
//!
//! The file is kept a whole MCAP file between chunks: after each chunk reaches the file, an end
//! of file (DataEnd, a Footer that points to no summary, the end magic) is written past it and
//! overwritten by whatever comes next. A recorder killed between chunks thus leaves a file that
//! any MCAP reader reads to its end (the readers find no summary and read it linearly); only a
//! kill in the middle of a chunk's write tears it, and [`crate::read`] still reads up to that
//! chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Write};
use std::os::unix::fs::FileExt;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError};
use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use msgs::Topic;

use crate::foxglove::{View, Views};
use crate::layout::{MESSAGE_ENCODING, METADATA_NAME, index, schema_name, schema_text};
use crate::{Counts, Error, Kind, Message, Result};

/// One MCAP channel and its next sequence number.
#[derive(Clone, Copy, Default)]
struct Channel {
    id: u16,
    sequence: u32,
}

/// An open recording: everything the writer thread owns.
pub(crate) struct Out {
    path: PathBuf,
    mcap: mcap::Writer<NoSeek<Sealable>>,
    /// The same file as `mcap` writes, to seal after each chunk.
    file: Sealable,
    lossless: [Channel; Topic::ALL.len()],
    /// `None` unless Foxglove views were asked for.
    views: Option<[Channel; View::ALL.len()]>,
    counts: Counts,
}

impl Out {
    /// Creates the file, writes the metadata and every channel, and flushes them, so that even a
    /// writer killed before its first message leaves a file that says what it is.
    pub(crate) fn create(
        path: PathBuf,
        kind: Kind,
        foxglove: bool,
        extra: &[(String, String)],
    ) -> Result<Out> {
        let file = File::create(&path).map_err(|source| Error::Io { path: path.clone(), source })?;
        let mcap_err = |e| Error::mcap(&path, e);
        // Compression runs on this (already separate) thread; zstd's own worker threads would
        // only compete with the graph's processes for the cores. Without seeking, mcap builds
        // each chunk in memory and writes it whole, so a killed writer leaves complete chunks
        // and at most a torn last record, never a chunk whose header is still a placeholder;
        // and the output may be a pipe.
        let options =
            mcap::WriteOptions::new().profile("reorient").compression_threads(0).disable_seeking(true);
        let file = Sealable::new(file).map_err(|source| Error::Io { path: path.clone(), source })?;
        let mut mcap = options.create(NoSeek::new(file.clone())).map_err(mcap_err)?;

        let mut metadata: BTreeMap<String, String> = extra.iter().cloned().collect();
        metadata.insert("kind".into(), kind.as_str().into());
        metadata.insert("schema_version".into(), msgs::SCHEMA_VERSION.to_string());
        mcap.write_metadata(&Metadata { name: METADATA_NAME.into(), metadata }).map_err(mcap_err)?;

        let no_metadata = BTreeMap::new();
        let mut lossless = [Channel::default(); Topic::ALL.len()];
        for topic in Topic::ALL {
            let text = schema_text(topic);
            let schema =
                mcap.add_schema(schema_name(topic), MESSAGE_ENCODING, text.as_bytes()).map_err(mcap_err)?;
            let id = mcap
                .add_channel(schema, topic.service_name(), MESSAGE_ENCODING, &no_metadata)
                .map_err(mcap_err)?;
            lossless[index(topic)] = Channel { id, sequence: 0 };
        }
        let views = if foxglove {
            let mut views = [Channel::default(); View::ALL.len()];
            for (slot, view) in views.iter_mut().zip(View::ALL) {
                // Views sharing a schema (four RawImages) get one schema record: the writer
                // deduplicates identical schemas.
                let schema = view.schema();
                let schema = mcap.add_schema(schema.name, schema.encoding, &schema.data).map_err(mcap_err)?;
                let id = mcap
                    .add_channel(schema, view.topic(), view.message_encoding(), &no_metadata)
                    .map_err(mcap_err)?;
                *slot = Channel { id, sequence: 0 };
            }
            Some(views)
        } else {
            None
        };
        mcap.flush().map_err(mcap_err)?;
        file.seal().map_err(|source| Error::Io { path: path.clone(), source })?;
        Ok(Out { path, mcap, lossless, views, file, counts: Counts::default() })
    }

    /// Writes messages until every sender is gone, then the summary. The counts are the
    /// written side only; the recorder adds what it received.
    ///
    /// Lossless bytes are written here as they come; the Foxglove views are converted on a
    /// thread of their own (the `/scene` view rebuilds a whole scene) and written when they are
    /// ready, so they may lag but never hold up a lossless message, and none is dropped. The
    /// open chunk is closed and the file flushed after each outcome (an episode's end) and at
    /// least every `flush_every` while data waits, so a killed writer loses at most that much.
    pub(crate) fn run(mut self, rx: Receiver<Message>, flush_every: Duration) -> Result<Counts> {
        let (to_views, views_in) = crossbeam_channel::bounded::<Message>(VIEW_QUEUE);
        let (views_out, shown) = crossbeam_channel::unbounded::<Result<Shown>>();
        let converter = match self.views {
            Some(_) => {
                let path = self.path.clone();
                let thread = std::thread::Builder::new()
                    .name("record-views".into())
                    .spawn(move || convert_views(views_in, views_out, path))
                    .map_err(|source| Error::Io { path: self.path.clone(), source })?;
                Some(thread)
            }
            None => {
                // Nothing will ever be converted: `shown` ends at once.
                drop(views_out);
                None
            }
        };
        let mut to_views = converter.as_ref().map(|_| to_views);
        // Without views nothing ever arrives on `shown`; `never` keeps select from spinning on
        // its closed channel.
        let no_views = crossbeam_channel::never();
        // When the oldest data not yet in the file was written: it goes out within `flush_every`.
        let mut unflushed_since: Option<Instant> = None;
        loop {
            // Idle with nothing unflushed: sleep until a message comes.
            let wait = unflushed_since.map_or(IDLE_WAIT, |t| flush_every.saturating_sub(t.elapsed()));
            let views_rx = if converter.is_some() { &shown } else { &no_views };
            crossbeam_channel::select! {
                recv(rx) -> msg => {
                    let Ok(msg) = msg else { break };
                    self.write(&msg)?;
                    unflushed_since.get_or_insert_with(Instant::now);
                    if msg.topic == Topic::Outcome {
                        self.flush()?;
                        unflushed_since = None;
                    }
                    if let Some(tx) = &to_views
                        && self.hand_to_views(tx, &shown, msg)?
                    {
                        unflushed_since.get_or_insert_with(Instant::now);
                    }
                }
                recv(views_rx) -> views => {
                    // The view thread only hangs up after its error (sent first) or at the end.
                    if let Ok(views) = views {
                        self.write_views(views?)?;
                        unflushed_since.get_or_insert_with(Instant::now);
                    }
                }
                default(wait) => {}
            }
            if unflushed_since.is_some_and(|t| t.elapsed() >= flush_every) {
                self.flush()?;
                unflushed_since = None;
            }
        }
        // Every message is in; the views still being converted are written before the summary.
        drop(to_views.take());
        for views in shown.iter() {
            self.write_views(views?)?;
        }
        if let Some(handle) = converter
            && handle.join().is_err()
        {
            return Err(Error::WriterGone { path: self.path.clone(), what: "lost its view thread" });
        }
        self.mcap.finish().map_err(|e| Error::mcap(&self.path, e))?;
        // The summary and footer ended the file; a last seal past them would only be garbage.
        self.file.finish().map_err(|source| Error::Io { path: self.path.clone(), source })?;
        Ok(self.counts)
    }

    /// Closes the open chunk, writes it to the file and seals the file after it.
    fn flush(&mut self) -> Result<()> {
        self.mcap.flush().map_err(|e| Error::mcap(&self.path, e))?;
        self.file.seal().map_err(|source| Error::Io { path: self.path.clone(), source })
    }

    /// Seals the file again if mcap closed a full chunk on its own since the last seal.
    fn reseal_if_grown(&mut self) -> Result<()> {
        self.file.reseal_if_grown().map_err(|source| Error::Io { path: self.path.clone(), source })
    }

    /// Queues `msg` for the view thread, writing finished views while its queue is full (the
    /// view thread never waits for this one, so this cannot deadlock). Returns whether views
    /// were written meanwhile.
    fn hand_to_views(
        &mut self,
        tx: &Sender<Message>,
        shown: &Receiver<Result<Shown>>,
        msg: Message,
    ) -> Result<bool> {
        let mut wrote = false;
        let mut msg = msg;
        loop {
            match tx.try_send(msg) {
                Ok(()) => return Ok(wrote),
                Err(TrySendError::Full(back)) => {
                    msg = back;
                    if let Ok(views) = shown.recv_timeout(Duration::from_millis(5)) {
                        self.write_views(views?)?;
                        wrote = true;
                    }
                }
                Err(TrySendError::Disconnected(_)) => {
                    // The view thread ended early; its error, if it had one, is waiting here.
                    for views in shown.try_iter() {
                        views?;
                    }
                    return Err(Error::WriterGone { path: self.path.clone(), what: "lost its view thread" });
                }
            }
        }
    }

    /// Writes one message's views, converted on the view thread.
    fn write_views(&mut self, shown: Shown) -> Result<()> {
        let Some(views) = self.views.as_mut() else { return Ok(()) };
        for (view, data) in shown.views {
            let channel = &mut views[view.index()];
            let header = MessageHeader {
                channel_id: channel.id,
                sequence: channel.sequence,
                log_time: shown.log_time_ns,
                publish_time: shown.publish_time_ns,
            };
            self.mcap.write_to_known_channel(&header, &data).map_err(|e| Error::mcap(&self.path, e))?;
            channel.sequence = channel.sequence.wrapping_add(1);
            self.counts.foxglove_messages += 1;
        }
        self.reseal_if_grown()
    }

    /// Writes one message to its lossless channel.
    fn write(&mut self, msg: &Message) -> Result<()> {
        let mcap_err = |e| Error::mcap(&self.path, e);
        let channel = &mut self.lossless[index(msg.topic)];
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: msg.log_time_ns,
            publish_time: msg.publish_time_ns,
        };
        self.mcap.write_to_known_channel(&header, &msg.data).map_err(mcap_err)?;
        channel.sequence = channel.sequence.wrapping_add(1);
        let c = self.counts.get_mut(msg.topic);
        c.written += 1;
        c.bytes += msg.data.len() as u64;
        self.reseal_if_grown()
    }
}

/// How long the writer sleeps when it has nothing to flush (a message wakes it at once).
const IDLE_WAIT: Duration = Duration::from_secs(3600);

/// Messages waiting for the view thread at most: about 70 MB of frames. Beyond it the writer
/// waits for the views (and the graph, through the recorder's queue, for the writer).
const VIEW_QUEUE: usize = 128;

/// One lossless message's Foxglove views, with its times.
#[derive(Debug)]
struct Shown {
    log_time_ns: u64,
    publish_time_ns: u64,
    views: Vec<(View, Vec<u8>)>,
}

/// The view thread: converts each message it is handed until the writer hangs up.
fn convert_views(rx: Receiver<Message>, tx: Sender<Result<Shown>>, path: PathBuf) {
    let mut converter = Views::new();
    for msg in rx {
        let views = converter
            .convert(msg.topic, &msg.data)
            .map(|views| Shown { log_time_ns: msg.log_time_ns, publish_time_ns: msg.publish_time_ns, views })
            .map_err(|source| Error::Invalid { path: path.clone(), source });
        let failed = views.is_err();
        if tx.send(views).is_err() || failed {
            return;
        }
    }
}

/// The recording's file as mcap writes it: every write lands at `end`, and [`Sealable::seal`]
/// writes an end of file after `end` without moving it, so that the next write replaces it.
/// Anything but a regular file (a pipe, a device) is written front to back and never sealed.
#[derive(Clone)]
struct Sealable {
    file: Arc<File>,
    state: Arc<Mutex<SealState>>,
    regular: bool,
}

#[derive(Default)]
struct SealState {
    /// Where the next write goes: the length of what mcap has written.
    end: u64,
    /// `end` when the file was last sealed (`None`: never).
    sealed_at: Option<u64>,
}

/// DataEnd (no CRC), a Footer that points to no summary, the end magic: a file that ends here
/// is a complete MCAP file without a summary.
const SEAL: [u8; 50] = {
    let mut seal = [0u8; 50];
    // DataEnd: opcode 0x0f, length 4, data_section_crc 0.
    seal[0] = 0x0f;
    seal[1] = 4;
    // Footer at 13: opcode 0x02, length 20, summary_start 0, summary_offset_start 0, crc 0.
    seal[13] = 0x02;
    seal[14] = 20;
    // Magic at 42.
    let magic = *b"\x89MCAP0\r\n";
    let mut i = 0;
    while i < 8 {
        seal[42 + i] = magic[i];
        i += 1;
    }
    seal
};

impl Sealable {
    fn new(file: File) -> io::Result<Self> {
        let regular = file.metadata()?.file_type().is_file();
        Ok(Sealable { file: Arc::new(file), state: Arc::default(), regular })
    }

    fn state(&self) -> std::sync::MutexGuard<'_, SealState> {
        // Only the writer thread writes; a poisoned lock means it panicked mid-write, and the
        // file is then only as good as `read` makes of it.
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Writes the end of file after what has been written.
    fn seal(&self) -> io::Result<()> {
        if !self.regular {
            return Ok(());
        }
        let mut state = self.state();
        self.file.write_all_at(&SEAL, state.end)?;
        state.sealed_at = Some(state.end);
        Ok(())
    }

    fn reseal_if_grown(&self) -> io::Result<()> {
        let grown = {
            let state = self.state();
            state.sealed_at != Some(state.end)
        };
        if grown { self.seal() } else { Ok(()) }
    }

    /// Cuts whatever seal lies past the real end (after the summary and footer).
    fn finish(&self) -> io::Result<()> {
        if !self.regular {
            return Ok(());
        }
        let state = self.state();
        self.file.set_len(state.end)?;
        self.file.sync_data()
    }
}

impl Write for Sealable {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut state = self.state();
        if self.regular {
            self.file.write_all_at(buf, state.end)?;
        } else {
            (&*self.file).write_all(buf)?;
        }
        state.end += buf.len() as u64;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}
