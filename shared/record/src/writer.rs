//! The writer thread's side: the MCAP file, its channels, and the Foxglove conversions.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use crossbeam_channel::Receiver;
use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use msgs::Topic;

use crate::foxglove::{View, views_of};
use crate::layout::{MESSAGE_ENCODING, METADATA_NAME, index, schema_name, schema_text};
use crate::scene_view::SceneView;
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
    mcap: mcap::Writer<NoSeek<BufWriter<File>>>,
    lossless: [Channel; Topic::ALL.len()],
    /// `None` unless Foxglove views were asked for.
    views: Option<[Channel; View::ALL.len()]>,
    scenes: SceneView,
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
        let mut mcap = options.create(NoSeek::new(BufWriter::new(file))).map_err(mcap_err)?;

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
                // Views sharing a schema (three RawImages) get one schema record: the writer
                // deduplicates identical schemas.
                let text = view.json_schema().to_string();
                let schema =
                    mcap.add_schema(view.schema_name(), "jsonschema", text.as_bytes()).map_err(mcap_err)?;
                let id = mcap.add_channel(schema, view.topic(), "json", &no_metadata).map_err(mcap_err)?;
                *slot = Channel { id, sequence: 0 };
            }
            Some(views)
        } else {
            None
        };
        mcap.flush().map_err(mcap_err)?;
        Ok(Out { path, mcap, lossless, views, scenes: SceneView::default(), counts: Counts::default() })
    }

    /// Writes messages until every sender is gone, then the summary. The counts are the
    /// written side only; the recorder adds what it received.
    pub(crate) fn run(mut self, rx: Receiver<Message>) -> Result<Counts> {
        for msg in rx {
            self.write(&msg)?;
        }
        self.mcap.finish().map_err(|e| Error::mcap(&self.path, e))?;
        let io = |source| Error::Io { path: self.path.clone(), source };
        // Dropping a BufWriter swallows its last write's error: flush by hand.
        self.mcap.into_inner().into_inner().flush().map_err(io)?;
        Ok(self.counts)
    }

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

        let Some(views) = self.views.as_mut() else { return Ok(()) };
        let shown = views_of(msg.topic, &msg.data, &mut self.scenes)
            .map_err(|source| Error::Invalid { path: self.path.clone(), source })?;
        for (view, json) in shown {
            let channel = &mut views[view.index()];
            let header = MessageHeader { channel_id: channel.id, sequence: channel.sequence, ..header };
            self.mcap.write_to_known_channel(&header, &json).map_err(mcap_err)?;
            channel.sequence = channel.sequence.wrapping_add(1);
            self.counts.foxglove_messages += 1;
        }
        Ok(())
    }
}
