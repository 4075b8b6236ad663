//! A killed writer: the file ends mid-chunk or at a chunk's seal, without a summary; every
//! complete chunk is read, and the writer's flushes put every message in one within a second.

use std::time::{Duration, Instant};

use record::{Message, Recorder, RecorderOptions};

use crate::common;

/// Twelve distinct frames, about 6.5 MB: several 1 MiB chunks.
fn frames() -> Vec<Message> {
    (0..12).map(|e| Message::encode(&*common::frame(e, 1_000 + e), 2_000 + e)).collect()
}

fn write(path: &std::path::Path, sent: &[Message]) {
    let options = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
    let mut recorder = Recorder::create(path, options).expect("create");
    for m in sent {
        recorder.record(m.clone()).expect("record");
    }
    recorder.finish().expect("finish");
}

fn assert_prefix(got: &[Message], sent: &[Message]) {
    for (i, (g, s)) in got.iter().zip(sent).enumerate() {
        assert!(g == s, "message {i} differs from the one sent");
    }
}

#[test]
fn a_file_cut_inside_a_later_chunk_keeps_every_complete_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let sent = frames();
    write(&path, &sent);
    let bytes = std::fs::read(&path).expect("file");
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("has a summary");
    let chunks = &summary.chunk_indexes;
    assert!(chunks.len() >= 4, "{} chunks: too few to cut one in the middle", chunks.len());

    for cut_chunk in [2, chunks.len() - 1] {
        let chunk = &chunks[cut_chunk];
        // What the complete chunks before the cut hold, by the file's own index.
        let expected: usize =
            chunks[..cut_chunk].iter().map(|c| summary.stream_chunk(&bytes, c).expect("chunk").count()).sum();
        assert!(expected > 0 && expected < sent.len());
        let cut = (chunk.chunk_start_offset + chunk.chunk_length / 2) as usize;
        let torn = dir.path().join(format!("torn-{cut_chunk}.mcap"));
        std::fs::write(&torn, &bytes[..cut]).expect("write");

        let run = record::read(&torn).expect("a torn file is not an error");
        assert!(run.truncated);
        assert_eq!(run.messages.len(), expected, "cut in chunk {cut_chunk}");
        assert_prefix(&run.messages, &sent);
        assert_eq!(run.metadata.get("kind").map(String::as_str), Some("run"));
    }
}

#[test]
fn a_file_cut_in_its_summary_keeps_every_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let sent = frames();
    write(&path, &sent);
    let bytes = std::fs::read(&path).expect("file");
    let torn = dir.path().join("torn.mcap");
    std::fs::write(&torn, &bytes[..bytes.len() - 20]).expect("write");
    let run = record::read(&torn).expect("read");
    assert!(run.truncated);
    assert_eq!(run.messages.len(), sent.len());
    assert!(!record::read(&path).expect("whole file").truncated);
}

/// Waits until `path` has not grown for `quiet` (30 s at most).
fn wait_until_still(path: &std::path::Path, quiet: Duration) {
    let (start, mut last, mut still_since) = (Instant::now(), 0, Instant::now());
    while still_since.elapsed() < quiet && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(50));
        let len = std::fs::metadata(path).expect("file").len();
        if len != last {
            (last, still_since) = (len, Instant::now());
        }
    }
}

/// Every message of `bytes` by mcap's own reader, which refuses a file that does not end
/// with a footer and the end magic.
fn read_by_mcap(bytes: &[u8]) -> usize {
    let mut n = 0;
    for m in mcap::MessageStream::new(bytes).expect("an MCAP file") {
        m.expect("a whole message");
        n += 1;
    }
    n
}

#[test]
fn a_recorder_that_never_finishes_leaves_every_message_written_within_a_second() {
    // A killed process: the recorder is leaked, so its writer thread never writes a summary,
    // as a killed writer would leave it; its periodic flush still writes the open chunk.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("killed.mcap");
    let sent = frames();
    let options = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
    let mut recorder = Recorder::create(&path, options).expect("create");
    for m in &sent {
        recorder.record(m.clone()).expect("record");
    }
    std::mem::forget(recorder);
    wait_until_still(&path, Duration::from_millis(1500));

    let run = record::read(&path).expect("a killed writer's file is not an error");
    assert!(run.truncated, "no summary: the recorder did not finish");
    assert_eq!(run.messages.len(), sent.len(), "the last chunk was flushed within a second");
    assert_prefix(&run.messages, &sent);
    let bytes = std::fs::read(&path).expect("file");
    assert_eq!(read_by_mcap(&bytes), sent.len(), "sealed: a whole MCAP file to mcap's reader too");
}

#[test]
fn an_episode_is_in_the_file_as_soon_as_its_outcome_is_recorded() {
    // No periodic flush within the test's time: only the outcome closes the chunk.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("episode.mcap");
    let options = RecorderOptions {
        foxglove: false,
        flush_every: Duration::from_secs(3600),
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(&path, options).expect("create");
    let episode = [
        Message::encode(&*common::truth(0, 1_000), 1_001),
        Message::encode(&*common::frame(0, 1_000), 1_002),
        Message::encode(&*common::outcome(0, 1_000), 1_003),
    ];
    for m in &episode {
        recorder.record(m.clone()).expect("record");
    }
    // The next episode's frame is still in the open chunk.
    recorder.record(Message::encode(&*common::frame(1, 2_000), 2_001)).expect("record");
    wait_until_still(&path, Duration::from_millis(500));
    let bytes = std::fs::read(&path).expect("file");
    assert_eq!(read_by_mcap(&bytes), episode.len(), "the finished episode, sealed");
    let run = record::read(&path).expect("read");
    assert!(run.truncated);
    assert_prefix(&run.messages, &episode);
    let counts = recorder.finish().expect("finish");
    assert_eq!(counts.get(msgs::Topic::RgbdFrame).written, 2);
    let run = record::read(&path).expect("finished");
    assert!(!run.truncated);
    assert_eq!(run.messages.len(), 4);
    let bytes = std::fs::read(&path).expect("file");
    assert!(mcap::Summary::read(&bytes).expect("summary").is_some(), "a finished file has its summary");
}

#[test]
fn a_seeking_writer_killed_mid_chunk_leaves_a_readable_file() {
    // mcap's default writer (not ours) streams a chunk behind a placeholder header and fills the
    // header in when the chunk ends; killed before that, the last chunk claims u64::MAX bytes.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("seeking.mcap");
    let sent = frames();
    // No BufWriter: every write reaches the file, as at a kill.
    let mut w = mcap::Writer::new(std::fs::File::create(&path).expect("create")).expect("writer");
    let metadata = [("kind", "run"), ("schema_version", "1")].map(|(k, v)| (k.to_string(), v.to_string()));
    w.write_metadata(&mcap::records::Metadata { name: "reorient".into(), metadata: metadata.into() })
        .expect("metadata");
    let schema = w.add_schema("reorient.msgs.RgbdFrame", "reorient-repr-c", b"RgbdFrame").expect("schema");
    let channel =
        w.add_channel(schema, "reorient/rgbd_frame", "reorient-repr-c", &Default::default()).expect("ch");
    for (i, m) in sent[..5].iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns,
        };
        w.write_to_known_channel(&header, &m.data).expect("message");
        if i == 2 {
            w.flush().expect("end the chunk");
        }
    }
    std::mem::forget(w);

    let run = record::read(&path).expect("a placeholder chunk is a tear, not an error");
    assert!(run.truncated);
    assert_eq!(run.messages.len(), 3, "frames 3 and 4 were in the open chunk");
    assert_prefix(&run.messages, &sent);
}

/// CPU time this process has used (user + system), from `/proc/self/stat`, in clock ticks.
#[cfg(target_os = "linux")]
fn cpu_ticks() -> u64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    // Fields after the command name in parentheses: state is field 3, utime 14, stime 15.
    let after = &stat[stat.rfind(')').expect("comm") + 2..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    fields[11].parse::<u64>().expect("utime") + fields[12].parse::<u64>().expect("stime")
}

#[cfg(target_os = "linux")]
#[test]
fn an_idle_recorder_sleeps_instead_of_spinning() {
    // Past its flush with nothing left to write, the writer waits for the next message; a
    // writer that polled would burn a core the graph's stages need.
    let dir = tempfile::tempdir().expect("tempdir");
    let options =
        RecorderOptions { foxglove: false, flush_every: Duration::from_millis(100), ..Default::default() };
    let mut recorder = Recorder::create(dir.path().join("idle.mcap"), options).expect("create");
    recorder.record(Message::encode(&*common::outcome(0, 1_000), 1_001)).expect("record");
    std::thread::sleep(Duration::from_millis(300));
    let before = cpu_ticks();
    std::thread::sleep(Duration::from_secs(2));
    let used = cpu_ticks() - before;
    // Clock ticks are 1/100 s here: a spinning thread would use about 200 in those 2 s.
    assert!(used < 50, "{used} ticks of CPU while idle");
    recorder.finish().expect("finish");
}
