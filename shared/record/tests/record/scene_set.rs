//! Scene sets: round trip, and every way one can be wrong.

use msgs::Topic;
use record::{
    Error, Kind, Message, Recorder, RecorderOptions, SceneSetEntry, read_scene_set, write_scene_set,
};

use crate::common;

fn entry(episode: u64) -> SceneSetEntry {
    let t = 1_000 * (episode + 1);
    SceneSetEntry {
        frame: common::frame(episode, t),
        prompt: *common::prompt(episode, t),
        truth: *common::truth(episode, t),
    }
}

/// A scene-set file of exactly these messages, bypassing `write_scene_set`'s checks.
fn raw_scene_set(path: &std::path::Path, messages: Vec<Message>) {
    let options = RecorderOptions { kind: Kind::SceneSet, foxglove: false, ..RecorderOptions::default() };
    let mut r = Recorder::create(path, options).expect("create");
    for m in messages {
        r.record(m).expect("record");
    }
    r.finish().expect("finish");
}

#[test]
fn a_scene_set_reads_back_in_order_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scenes.mcap");
    let entries: Vec<_> = [5, 2, 9].into_iter().map(entry).collect();
    write_scene_set(&path, &entries, &common::metadata()).expect("write");

    let back = read_scene_set(&path).expect("read");
    assert_eq!(back.iter().map(SceneSetEntry::episode).collect::<Vec<_>>(), vec![5, 2, 9]);
    for (got, want) in back.iter().zip(&entries) {
        assert!(msgs::bytes_of(&*got.frame) == msgs::bytes_of(&*want.frame));
        assert_eq!(msgs::bytes_of(&got.prompt), msgs::bytes_of(&want.prompt));
        assert_eq!(msgs::bytes_of(&got.truth), msgs::bytes_of(&want.truth));
    }
    let recording = record::read(&path).expect("read");
    assert_eq!(recording.kind, Kind::SceneSet);
    assert_eq!(recording.metadata.get("planner").map(String::as_str), Some("reorientdiff"));
}

#[test]
fn a_run_is_not_a_scene_set() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path, RecorderOptions { foxglove: false, ..RecorderOptions::default() })
        .expect("create");
    for m in common::episode(0, 100) {
        r.record(m).expect("record");
    }
    r.finish().expect("finish");
    let err = read_scene_set(&path).expect_err("a run").to_string();
    assert!(err.contains("run.mcap: not a scene set (a recorded run"), "{err}");
}

#[test]
fn an_empty_scene_set_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("empty.mcap");
    assert!(matches!(write_scene_set(&path, &[], &[]), Err(Error::EmptySceneSet { .. })));
    raw_scene_set(&path, Vec::new());
    let err = read_scene_set(&path).expect_err("empty");
    assert!(matches!(err, Error::EmptySceneSet { .. }), "{err}");
    assert!(err.to_string().contains("empty.mcap"), "{err}");
}

#[test]
fn an_episode_missing_a_message_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scenes.mcap");
    let e = entry(3);
    raw_scene_set(&path, vec![Message::encode(&*e.frame, 1), Message::encode(&e.prompt, 1)]);
    let err = read_scene_set(&path).expect_err("no truth");
    assert!(matches!(err, Error::MissingInEpisode { episode: 3, topic: Topic::SceneTruth, .. }), "{err}");
    assert!(err.to_string().contains("episode 3 has no reorient/scene_truth"), "{err}");

    raw_scene_set(&path, vec![Message::encode(&e.prompt, 1), Message::encode(&e.truth, 1)]);
    let err = read_scene_set(&path).expect_err("no frame");
    assert!(matches!(err, Error::MissingInEpisode { episode: 3, topic: Topic::RgbdFrame, .. }), "{err}");
}

#[test]
fn duplicate_episodes_are_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scenes.mcap");
    let err = write_scene_set(&path, &[entry(1), entry(1)], &[]).expect_err("duplicate");
    assert!(matches!(err, Error::DuplicateEpisode { episode: 1, .. }), "{err}");

    let (a, b) = (entry(1), entry(1));
    raw_scene_set(
        &path,
        vec![
            Message::encode(&*a.frame, 1),
            Message::encode(&a.prompt, 1),
            Message::encode(&a.truth, 1),
            Message::encode(&b.truth, 2),
        ],
    );
    let err = read_scene_set(&path).expect_err("duplicate truth");
    assert!(matches!(err, Error::DuplicateEpisode { episode: 1, topic: Topic::SceneTruth, .. }), "{err}");
}

#[test]
fn an_entry_mixing_episodes_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut e = entry(1);
    e.truth.header.episode = 2;
    let err = write_scene_set(dir.path().join("x.mcap"), &[e], &[]).expect_err("mixed");
    assert!(matches!(err, Error::EpisodeMismatch { frame: 1, truth: 2, .. }), "{err}");
}

#[test]
fn a_torn_scene_set_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scenes.mcap");
    write_scene_set(&path, &[entry(1), entry(2)], &[]).expect("write");
    let bytes = std::fs::read(&path).expect("file");
    std::fs::write(&path, &bytes[..bytes.len() - 20]).expect("cut");
    assert!(matches!(read_scene_set(&path), Err(Error::TruncatedSceneSet { .. })));
}
