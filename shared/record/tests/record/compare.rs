//! Comparing recordings: timestamps never count, content always does.

use msgs::Topic;
use record::{Message, Recorder, RecorderOptions, Recording, compare, compare_masked, mask_planning_ms};

use crate::common;

/// Writes `messages` and reads them back.
fn recording(dir: &tempfile::TempDir, name: &str, messages: &[Message]) -> Recording {
    let path = dir.path().join(name);
    let mut r = Recorder::create(&path, RecorderOptions { foxglove: false, ..RecorderOptions::default() })
        .expect("create");
    for m in messages {
        r.record(m.clone()).expect("record");
    }
    r.finish().expect("finish");
    record::read(&path).expect("read")
}

fn run() -> Vec<Message> {
    (0..2).flat_map(|e| common::episode(e, 10_000 * (e + 1))).collect()
}

#[test]
fn identical_recordings_have_no_diffs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b) = (recording(&dir, "a.mcap", &run()), recording(&dir, "b.mcap", &run()));
    assert_eq!(compare(&a, &b, &Topic::ALL), vec![]);
}

#[test]
fn one_changed_byte_in_a_pose_batch_is_reported() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut changed = run();
    let (index, _) =
        changed.iter().enumerate().filter(|(_, m)| m.topic == Topic::PoseBatch).nth(1).expect("second batch");
    let offset = std::mem::offset_of!(msgs::PoseBatch, poses) + 5;
    changed[index].data[offset] ^= 1;
    let (a, b) = (recording(&dir, "a.mcap", &run()), recording(&dir, "b.mcap", &changed));

    let diffs = compare(&a, &b, &Topic::ALL);
    assert_eq!(diffs.len(), 1, "{diffs:?}");
    let d = &diffs[0];
    assert_eq!(d.topic, Topic::PoseBatch);
    assert_eq!((d.count_a, d.count_b, d.differing), (2, 2, 1));
    let first = d.first.expect("first difference");
    assert_eq!((first.index, first.episode, first.offset), (1, 1, Some(offset)));
    assert!(d.to_string().contains("reorient/pose_batch"), "{d}");
    // Only the topics asked about are compared.
    assert_eq!(compare(&a, &b, &[Topic::RgbdFrame, Topic::Outcome]), vec![]);
}

#[test]
fn recordings_differing_only_in_timestamps_have_no_diffs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut later = run();
    for m in &mut later {
        // Every header timestamp and both MCAP times move; nothing else does.
        let mut h = m.header().expect("header");
        h.capture_ns += 777;
        h.stage_start_ns += 1_234;
        h.stage_end_ns += 99_999;
        let mut header = msgs::zeroed::<msgs::SceneTruth>();
        header.header = h;
        m.data[..size_of::<msgs::Header>()]
            .copy_from_slice(&msgs::bytes_of(&*header)[..size_of::<msgs::Header>()]);
        m.log_time_ns += 5_000;
        m.publish_time_ns = h.stage_end_ns;
    }
    let (a, b) = (recording(&dir, "a.mcap", &run()), recording(&dir, "b.mcap", &later));
    assert_ne!(a.messages[0].data, b.messages[0].data, "the bytes did change");
    assert_eq!(compare(&a, &b, &Topic::ALL), vec![]);

    // A different seed is content, not timing.
    let mut reseeded = run();
    reseeded[0].data[std::mem::offset_of!(msgs::Header, seed)] ^= 1;
    let c = recording(&dir, "c.mcap", &reseeded);
    let diffs = compare(&a, &c, &Topic::ALL);
    assert_eq!(diffs.len(), 1);
    assert_eq!(diffs[0].topic, Topic::RgbdFrame);
    assert!(diffs[0].to_string().contains("header byte"), "{}", diffs[0]);
}

#[test]
fn planning_time_differs_unless_masked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut slower = run();
    for m in slower.iter_mut().filter(|m| m.topic == Topic::Outcome) {
        let mut o = msgs::from_bytes::<msgs::Outcome>(&m.data).expect("outcome");
        o.planning_ms += 3.25;
        m.data = msgs::bytes_of(&*o).to_vec();
    }
    let (a, b) = (recording(&dir, "a.mcap", &run()), recording(&dir, "b.mcap", &slower));
    let diffs = compare(&a, &b, &Topic::ALL);
    assert_eq!(diffs.iter().map(|d| d.topic).collect::<Vec<_>>(), vec![Topic::Outcome]);
    assert_eq!(diffs[0].differing, 2);
    assert_eq!(compare_masked(&a, &b, &Topic::ALL, &mask_planning_ms), vec![]);
}

#[test]
fn a_missing_message_is_reported_with_both_counts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut fewer = run();
    fewer.pop(); // the last outcome
    let (a, b) = (recording(&dir, "a.mcap", &run()), recording(&dir, "b.mcap", &fewer));
    let diffs = compare(&a, &b, &Topic::ALL);
    assert_eq!(diffs.len(), 1);
    let d = &diffs[0];
    assert_eq!((d.topic, d.count_a, d.count_b), (Topic::Outcome, 2, 1));
    let first = d.first.expect("first");
    assert_eq!((first.index, first.episode, first.offset), (1, 1, None));
}
