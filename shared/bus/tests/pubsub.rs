//! A frame written in place by one thread arrives intact at a subscriber in an isolated domain;
//! a full subscriber buffer makes the publisher wait instead of overwriting.

use std::sync::Arc;
use std::time::Duration;

use bus::{Backpressure, Domain, Sizes, publish_in_place, publisher, subscriber};
use msgs::{FRAME_PIXELS, Header, RgbdFrame, Topic};

#[test]
fn a_frame_goes_through_shared_memory_in_place() {
    let domain = Domain::new(&format!("test-{}", std::process::id())).expect("domain");
    let node = domain.node("camera").expect("node");
    let sub_node = domain.node("perception").expect("node");
    let sizes = Sizes::default();
    let sub = subscriber::<RgbdFrame>(&sub_node, Topic::RgbdFrame, sizes).expect("subscriber");
    let publ = publisher::<RgbdFrame>(&node, Topic::RgbdFrame, sizes, Default::default()).expect("publisher");
    for seq in 0..3u64 {
        let receivers = publish_in_place(&publ, Topic::RgbdFrame, |f| {
            f.header = Header::new(Topic::RgbdFrame, 7, seq, 11, 1000 + seq);
            for (i, px) in f.rgb.iter_mut().enumerate() {
                *px = (i as u64 + seq) as u8;
            }
            f.depth[FRAME_PIXELS - 1] = 0.5 + seq as f32;
        })
        .expect("published");
        assert_eq!(receivers, 1);
    }
    for seq in 0..3u64 {
        let s = sub.receive().expect("receive").expect("a sample is waiting");
        s.header.check(Topic::RgbdFrame).expect("header");
        assert_eq!((s.header.episode, s.header.sequence, s.header.capture_ns), (7, seq, 1000 + seq));
        assert!(s.rgb.iter().enumerate().all(|(i, &px)| px == (i as u64 + seq) as u8));
        assert_eq!(s.depth[0], 0.0);
        assert_eq!(s.depth[FRAME_PIXELS - 1], 0.5 + seq as f32);
    }
    assert!(sub.receive().expect("receive").is_none(), "nothing more, nothing lost");
}

#[test]
fn other_domains_do_not_see_each_other() {
    let a = Domain::new(&format!("iso-a-{}", std::process::id())).expect("domain");
    let b = Domain::new(&format!("iso-b-{}", std::process::id())).expect("domain");
    let (na, nb) = (a.node("a").expect("node"), b.node("b").expect("node"));
    let sizes = Sizes::default();
    let sub_b = subscriber::<msgs::SceneTruth>(&nb, Topic::SceneTruth, sizes).expect("subscriber");
    let pub_a =
        publisher::<msgs::SceneTruth>(&na, Topic::SceneTruth, sizes, Default::default()).expect("publisher");
    let n = publish_in_place(&pub_a, Topic::SceneTruth, |m| m.scene_seed = 5).expect("published");
    assert_eq!(n, 0, "domain a has no subscriber");
    assert!(sub_b.receive().expect("receive").is_none());
}

#[test]
fn bad_domain_names_are_refused() {
    for bad in ["", "has space", "slash/name", &"x".repeat(33)] {
        let err = Domain::new(bad).err().expect("refused").to_string();
        assert!(err.contains("domain"), "{err}");
    }
}

#[test]
fn a_full_buffer_makes_the_publisher_wait_and_nothing_is_overwritten() {
    let domain = Domain::new(&format!("full-{}", std::process::id())).expect("domain");
    let sizes = Sizes { buffer: 2, ..Sizes::default() };
    let reader_node = domain.node("slow-reader").expect("node");
    let sub = subscriber::<msgs::Outcome>(&reader_node, Topic::Outcome, sizes).expect("subscriber");
    let waits = Arc::new(Backpressure::default());
    let (ready_tx, ready) = std::sync::mpsc::channel();
    let (go, go_rx) = std::sync::mpsc::channel();
    let writer = {
        let (name, waits) = (domain.name().to_string(), Arc::clone(&waits));
        std::thread::spawn(move || {
            let domain = Domain::new(&name).expect("domain");
            let node = domain.node("writer").expect("node");
            let publ = publisher::<msgs::Outcome>(&node, Topic::Outcome, sizes, waits).expect("publisher");
            ready_tx.send(()).expect("ready");
            go_rx.recv().expect("go");
            // Two fill the buffer; the third must wait for the reader, not replace the first.
            for seq in 0..3u64 {
                let n = publish_in_place(&publ, Topic::Outcome, |o| {
                    o.header = Header::new(Topic::Outcome, seq, seq, 0, 0);
                })
                .expect("published");
                assert_eq!(n, 1, "sample {seq} delivered");
            }
        })
    };
    // A subscriber connects to a new publisher when it next looks for samples (iceoryx2 does
    // not wait on a buffer that no connected reader will ever drain).
    ready.recv().expect("publisher created");
    assert!(sub.receive().expect("receive").is_none());
    go.send(()).expect("go");
    std::thread::sleep(Duration::from_millis(300));
    assert!(!writer.is_finished(), "the third sample waits while the buffer is full");
    let mut seen = Vec::new();
    while seen.len() < 3 {
        if let Some(s) = sub.receive().expect("receive") {
            seen.push(s.header.sequence);
        }
    }
    writer.join().expect("writer");
    assert_eq!(seen, [0, 1, 2], "every sample arrives, in order");
    let (waited, undelivered) = waits.take();
    assert!(waited >= Duration::from_millis(200), "the wait is reported: {waited:?}");
    assert_eq!(undelivered, 0);
}
