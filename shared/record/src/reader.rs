//! Reading a recording back, including one whose writer was killed.
//!
//! The file is read front to back with mcap's sans-io linear reader, which needs no summary. A
//! chunk is used only once its CRC checks over the whole chunk (`prevalidate_chunk_crcs`), so a
//! torn last chunk contributes nothing and every complete chunk before it contributes all its
//! messages. Reaching the end of the file anywhere but after the end magic is a tear, and so is
//! a chunk left with the placeholder header of a seeking writer killed mid-chunk (other MCAP
//! writers; ours does not seek): `truncated` is set and what came before is kept. A file that
//! ends with the seal our writer leaves after each chunk (a footer without summary) is whole
//! but unfinished: also `truncated`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use mcap::McapError;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use msgs::Topic;

use crate::layout::{METADATA_NAME, lossless_topic};
use crate::{Error, Kind, Message, Result};

/// A recording read back: its kind, its metadata and its lossless messages in file order.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The file it was read from (for error messages).
    pub path: PathBuf,
    pub kind: Kind,
    /// The `reorient` metadata record, `kind` and `schema_version` included.
    pub metadata: BTreeMap<String, String>,
    /// Messages of the lossless channels, in file order; Foxglove views are not read back.
    pub messages: Vec<Message>,
    /// The file ended before its summary (a killed writer): the messages are those of every
    /// complete chunk.
    pub truncated: bool,
}

impl Recording {
    /// The messages of one topic, in file order.
    pub fn by_topic(&self, topic: Topic) -> impl Iterator<Item = &Message> + '_ {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// This recording with only the messages of the episodes `keep` says yes to.
    pub fn only_episodes(&self, keep: impl Fn(u64) -> bool) -> Recording {
        let messages = self
            .messages
            .iter()
            .filter(|m| msgs::header_of(&m.data).is_ok_and(|h| keep(h.episode)))
            .cloned()
            .collect();
        Recording { messages, ..self.clone() }
    }

    /// The episodes that have an outcome, in file order.
    pub fn finished_episodes(&self) -> Vec<u64> {
        self.by_topic(Topic::Outcome)
            .filter_map(|m| msgs::header_of(&m.data).ok())
            .map(|h| h.episode)
            .collect()
    }

    /// Every message of `T`'s topic, decoded.
    pub fn of<T: msgs::Message>(&self) -> Result<Vec<Box<T>>> {
        self.by_topic(T::TOPIC)
            .enumerate()
            .map(|(index, m)| {
                msgs::from_bytes::<T>(&m.data).map_err(|source| Error::Decode {
                    path: self.path.clone(),
                    topic: T::TOPIC,
                    index,
                    source,
                })
            })
            .collect()
    }
}

/// Reads a recording written by [`crate::Recorder`] (or [`crate::write_scene_set`]).
///
/// Errors: the file cannot be read, is not MCAP, has a damaged record, lacks the `reorient`
/// metadata, was recorded with another schema version, or holds a lossless message that is not
/// a whole message of its topic. A tear at the end is not an error.
pub fn read(path: impl AsRef<Path>) -> Result<Recording> {
    let path = path.as_ref().to_path_buf();
    let io_err = |source| Error::Io { path: path.clone(), source };
    let mut file = File::open(&path).map_err(io_err)?;
    let mut left = file.metadata().map_err(io_err)?.len() as usize;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_prevalidate_chunk_crcs(true));

    // Channel id -> its topic when it is one of our lossless channels.
    let mut channels: HashMap<u16, Option<Topic>> = HashMap::new();
    let mut metadata = None;
    let mut messages = Vec::new();
    let mut seen_record = false;
    let mut truncated = false;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // A damaged length can ask for exabytes: never ask for more than the file has
                // left (at the end, reading nothing is the end of the file inside a record).
                let got = read_some(&mut file, reader.insert(need.min(left.max(1)))).map_err(io_err)?;
                left = left.saturating_sub(got);
                reader.notify_read(got);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            // Before the first record the file is not MCAP (bad magic, or empty).
            Err(cause) if !seen_record => return Err(Error::NotMcap { path, cause }),
            // The end of the file inside a record, or a chunk whose header is still the
            // placeholder a seeking writer puts there until the chunk is done (lengths all ones).
            Err(McapError::UnexpectedEof | McapError::UnexpectedEoc) => {
                truncated = true;
                break;
            }
            Err(source) => return Err(Error::mcap(&path, source)),
        };
        seen_record = true;
        match mcap::parse_record(opcode, data).map_err(|e| Error::mcap(&path, e))? {
            Record::Channel(c) => {
                channels.insert(c.id, lossless_topic(&c.topic, &c.message_encoding));
            }
            Record::Message { header, data } => {
                if let Some(Some(topic)) = channels.get(&header.channel_id) {
                    messages.push(Message {
                        topic: *topic,
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        data: data.into_owned(),
                    });
                }
            }
            Record::Metadata(m) if m.name == METADATA_NAME && metadata.is_none() => {
                metadata = Some(m.metadata)
            }
            // The seal a recorder leaves after each chunk: it was killed before its summary.
            Record::Footer(f) if f.summary_start == 0 => truncated = true,
            _ => {}
        }
    }

    let metadata = metadata.ok_or_else(|| Error::NotReorient { path: path.clone() })?;
    let kind = kind_of(&path, &metadata)?;
    let mut per_topic = [0usize; Topic::ALL.len()];
    for m in &messages {
        let index = &mut per_topic[crate::layout::index(m.topic)];
        m.validate().map_err(|source| Error::Decode {
            path: path.clone(),
            topic: m.topic,
            index: *index,
            source,
        })?;
        *index += 1;
    }
    Ok(Recording { path, kind, metadata, messages, truncated })
}

/// The kind the metadata names, after checking its schema version is this build's.
fn kind_of(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Kind> {
    let get = |key: &str| {
        metadata.get(key).ok_or_else(|| Error::Metadata {
            path: path.to_path_buf(),
            key: key.into(),
            why: "missing".into(),
        })
    };
    let version = get("schema_version")?;
    if *version != msgs::SCHEMA_VERSION.to_string() {
        return Err(Error::SchemaVersion {
            path: path.to_path_buf(),
            got: version.clone(),
            expected: msgs::SCHEMA_VERSION,
        });
    }
    let kind = get("kind")?;
    Kind::parse(kind).ok_or_else(|| Error::Metadata {
        path: path.to_path_buf(),
        key: "kind".into(),
        why: format!("{kind:?} is neither \"run\" nor \"scene_set\""),
    })
}

/// One `read`, retried when a signal interrupts it (`Read`'s contract); 0 means end of file.
fn read_some(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match file.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}
