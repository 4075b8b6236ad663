//! What is refused, and how the refusal reads.

use msgs::{Header, PoseBatch, Topic};
use record::{Error, Message, Recorder, RecorderOptions};

use crate::common;

fn recorder(dir: &tempfile::TempDir) -> Recorder {
    let options = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
    Recorder::create(dir.path().join("run.mcap"), options).expect("create")
}

#[test]
fn a_message_of_the_wrong_size_is_refused_naming_its_topic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut r = recorder(&dir);
    let mut m = Message::encode(&*common::poses(0, 10), 20);
    m.data.pop();
    let err = r.record(m).expect_err("short message").to_string();
    assert!(err.contains("reorient/pose_batch") && err.contains("bytes"), "{err}");
    // Labelled as another topic: the size is that topic's, not a pose batch's.
    let mut m = Message::encode(&*common::poses(0, 10), 20);
    m.topic = Topic::GraspSet;
    let err = r.record(m).expect_err("wrong topic").to_string();
    assert!(err.contains("reorient/grasp_set"), "{err}");
    let counts = r.finish().expect("nothing was accepted, nothing lost");
    assert_eq!(counts.get(Topic::PoseBatch).received, 0);
}

#[test]
fn a_message_of_another_schema_version_or_topic_header_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut r = recorder(&dir);
    let mut batch = common::poses(0, 10);
    batch.header.schema = msgs::SCHEMA_VERSION + 1;
    let err = r.record(Message::encode(&*batch, 20)).expect_err("new schema").to_string();
    assert!(err.contains("reorient/pose_batch") && err.contains("schema version"), "{err}");
    // Same size as a pose batch, but the header says another topic.
    let mut batch = common::poses(0, 10);
    batch.header = Header { topic: Topic::Outcome as u32, ..batch.header };
    let err = r.record(Message::encode(&*batch, 20)).expect_err("header topic").to_string();
    assert!(err.contains("reorient/pose_batch") && err.contains("reorient/outcome"), "{err}");
    r.record(Message::encode(&*common::poses(0, 10), 20)).expect("a good one still goes");
    assert_eq!(r.finish().expect("finish").get(Topic::PoseBatch).written, 1);
}

#[test]
fn reserved_metadata_keys_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let metadata = vec![("kind".to_string(), "scene_set".to_string())];
    let options = RecorderOptions { metadata, ..RecorderOptions::default() };
    let err = Recorder::create(dir.path().join("x.mcap"), options).err().expect("reserved key");
    assert!(matches!(&err, Error::Metadata { key, .. } if key == "kind"), "{err}");
}

#[test]
fn a_file_that_is_not_mcap_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("notes.mcap");
    std::fs::write(&path, "this is a text file, not a recording\n").expect("write");
    let err = record::read(&path).expect_err("not mcap");
    assert!(matches!(err, Error::NotMcap { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("notes.mcap") && text.contains("not an MCAP file"), "{text}");
    std::fs::write(&path, "").expect("write");
    assert!(matches!(record::read(&path), Err(Error::NotMcap { .. })), "an empty file is not MCAP either");
    let missing = dir.path().join("missing.mcap");
    assert!(matches!(record::read(&missing), Err(Error::Io { .. })));
}

#[test]
fn a_foreign_mcap_is_not_a_reorient_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("foreign.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).expect("create"));
    let mut w = mcap::Writer::new(file).expect("writer");
    let ch = w.add_channel(0, "/chatter", "json", &Default::default()).expect("channel");
    let header = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 1, publish_time: 1 };
    w.write_to_known_channel(&header, b"{\"data\": \"hello\"}").expect("message");
    w.finish().expect("finish");
    drop(w);
    let err = record::read(&path).expect_err("foreign").to_string();
    assert!(err.contains("foreign.mcap") && err.contains("not a reorient recording"), "{err}");
    let err = record::read_scene_set(&path).expect_err("foreign").to_string();
    assert!(err.contains("foreign.mcap") && err.contains("not a scene set"), "{err}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_device_that_refuses_writes_fails_create_not_a_panic() {
    let err = Recorder::create("/dev/full", RecorderOptions::default()).err().expect("no space");
    assert!(err.to_string().contains("/dev/full"), "{err}");
}

#[test]
fn of_decodes_only_its_own_topic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut r = recorder(&dir);
    r.record(Message::encode(&*common::poses(3, 10), 20)).expect("record");
    r.finish().expect("finish");
    let run = record::read(dir.path().join("run.mcap")).expect("read");
    assert_eq!(run.of::<PoseBatch>().expect("pose batches").len(), 1);
    assert!(run.of::<msgs::Outcome>().expect("no outcomes").is_empty());
}

#[cfg(target_os = "linux")]
#[test]
fn a_writer_thread_that_fails_hands_its_error_to_record() {
    // A FIFO whose reader goes away after the file's start: the writer thread's first chunk
    // then meets a broken pipe, and `record` must report that error rather than panic or hang.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("pipe.mcap");
    let made = std::process::Command::new("mkfifo").arg(&path).status().expect("mkfifo runs");
    assert!(made.success());
    let (close, closed) = std::sync::mpsc::channel::<()>();
    let reader_path = path.clone();
    let reader = std::thread::spawn(move || {
        let pipe = std::fs::File::open(reader_path).expect("open the reading end");
        closed.recv().ok();
        drop(pipe);
    });
    // The file's start (header, metadata, channels) fits in the pipe's buffer.
    let options = RecorderOptions { foxglove: false, queue: 1, ..RecorderOptions::default() };
    let mut r = Recorder::create(&path, options).expect("create");
    close.send(()).expect("reader waits");
    reader.join().expect("reader");

    let frame = Message::encode(&*common::frame(0, 1), 2);
    let err =
        (0..100).find_map(|_| r.record(frame.clone()).err()).expect("the writer fails within 100 frames");
    assert!(matches!(err, Error::Io { .. }), "{err}");
    assert!(err.to_string().contains("pipe.mcap"), "{err}");
    let again = r.record(frame).expect_err("still failed").to_string();
    assert!(again.contains("writer thread"), "{again}");
    assert!(r.finish().is_err());
}

#[test]
fn garbage_after_the_magic_is_an_error_not_an_allocation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("garbage.mcap");
    // The bytes after the magic read as a record with a length of exabytes.
    std::fs::write(&path, b"\x89MCAP0\r\nnot really an mcap file at all").expect("write");
    let err = record::read(&path).expect_err("garbage").to_string();
    assert!(err.contains("garbage.mcap"), "{err}");
}
