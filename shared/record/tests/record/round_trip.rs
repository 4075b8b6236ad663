//! A run of every topic comes back byte for byte, with its kind, metadata and counts.

use msgs::{PoseBatch, Topic};
use record::{Kind, Recorder, RecorderOptions};

use crate::common;

#[test]
fn a_run_of_every_topic_reads_back_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let sent: Vec<_> = (0..3).flat_map(|e| common::episode(e, 1_000_000 * (e + 1))).collect();
    let options = RecorderOptions { metadata: common::metadata(), queue: 2, ..RecorderOptions::default() };
    let mut recorder = Recorder::create(&path, options).expect("create");
    for m in &sent {
        recorder.record(m.clone()).expect("record");
    }
    let counts = recorder.finish().expect("finish");
    for topic in Topic::ALL {
        let c = counts.get(topic);
        assert_eq!((c.received, c.written), (3, 3), "{topic:?}");
        assert_eq!(c.bytes, 3 * msgs::size_of_topic(topic) as u64, "{topic:?}");
    }
    assert!(counts.complete());
    let table = counts.to_string();
    assert!(table.contains("reorient/rgbd_frame") && table.contains("received"), "{table}");

    let run = record::read(&path).expect("read");
    assert_eq!(run.kind, Kind::Run);
    assert!(!run.truncated);
    assert_eq!(run.metadata.get("kind").map(String::as_str), Some("run"));
    assert_eq!(run.metadata.get("schema_version"), Some(&msgs::SCHEMA_VERSION.to_string()));
    for (k, v) in common::metadata() {
        assert_eq!(run.metadata.get(&k), Some(&v), "{k}");
    }
    assert_eq!(run.messages.len(), sent.len());
    for (i, (got, want)) in run.messages.iter().zip(&sent).enumerate() {
        assert_eq!(got.topic, want.topic, "message {i}");
        assert_eq!(
            (got.log_time_ns, got.publish_time_ns),
            (want.log_time_ns, want.publish_time_ns),
            "message {i}"
        );
        assert!(got.data == want.data, "message {i} ({:?}) differs", want.topic);
    }
    assert_eq!(run.by_topic(Topic::GraspSet).count(), 3);
    let batches = run.of::<PoseBatch>().expect("decode");
    assert_eq!(batches.len(), 3);
    assert_eq!(batches[2].header.episode, 2);
    assert_eq!(batches[2].poses(), common::poses(2, 0).poses());
}

#[test]
fn lossless_channels_are_named_after_topics_and_types() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let options = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
    let mut recorder = Recorder::create(&path, options).expect("create");
    for m in common::episode(0, 5_000) {
        recorder.record(m).expect("record");
    }
    recorder.finish().expect("finish");

    let bytes = std::fs::read(&path).expect("file");
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("has a summary");
    assert_eq!(summary.channels.len(), Topic::ALL.len(), "no Foxglove channels without foxglove");
    let mut sequences = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        let topic = Topic::ALL.into_iter().find(|t| t.service_name() == m.channel.topic).expect("a topic");
        assert_eq!(m.channel.message_encoding, "reorient-repr-c");
        let schema = m.channel.schema.as_ref().expect("schema");
        assert_eq!(schema.name, record::schema_name(topic));
        assert_eq!(schema.encoding, "reorient-repr-c");
        let text = String::from_utf8(schema.data.to_vec()).expect("text");
        assert!(text.contains(&msgs::size_of_topic(topic).to_string()), "{text}");
        sequences.push(m.sequence);
    }
    assert_eq!(sequences, vec![0; Topic::ALL.len()], "one message per channel, each the channel's first");
}
