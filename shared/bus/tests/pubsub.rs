//! A frame written in place by one thread arrives intact at a subscriber in an isolated domain.

use bus::{Domain, Sizes, publish_in_place, publisher, subscriber};
use msgs::{FRAME_PIXELS, Header, RgbdFrame, Topic};

#[test]
fn a_frame_goes_through_shared_memory_in_place() {
    let domain = Domain::new(&format!("test-{}", std::process::id())).expect("domain");
    let node = domain.node("camera").expect("node");
    let sub_node = domain.node("perception").expect("node");
    let sizes = Sizes::default();
    let sub = subscriber::<RgbdFrame>(&sub_node, Topic::RgbdFrame, sizes).expect("subscriber");
    let publ = publisher::<RgbdFrame>(&node, Topic::RgbdFrame, sizes).expect("publisher");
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
    let pub_a = publisher::<msgs::SceneTruth>(&na, Topic::SceneTruth, sizes).expect("publisher");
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
