//! Two bridges joined over Zenoh on 127.0.0.1, each in its own iceoryx2 domain as two hosts
//! would be: messages arrive byte for byte, lifecycle signals cross, bad bytes are refused
//! with the topic named, and a bridge that ends with its peers does.

use std::net::TcpListener;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bridge::{Bridge, BridgeError, BridgeSpec, Traffic};
use bus::{Domain, LifecycleListener, Signal, Sizes, Wake};
use msgs::{Header, RgbdFrame, Topic};

fn sizes(_: Topic) -> Sizes {
    Sizes { publishers: 2, subscribers: 4, nodes: 8, buffer: 4, history: 0 }
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn spec(run: &str, host: &str, peer: &str, port: u16, listens: bool) -> BridgeSpec {
    let endpoint = vec![format!("tcp/127.0.0.1:{port}")];
    let (listen, connect) = if listens { (endpoint, vec![]) } else { (vec![], endpoint) };
    let (send, receive) =
        if listens { (vec![Topic::RgbdFrame], vec![]) } else { (vec![], vec![Topic::RgbdFrame]) };
    BridgeSpec {
        run: run.into(),
        host: host.into(),
        domain: format!("{run}-{host}"),
        listen,
        connect,
        send,
        receive,
        relay: if listens { vec![3] } else { vec![] },
        peers: vec![peer.into()],
        sizes,
    }
}

/// A bridge on a thread of its own (its iceoryx2 ports stay there): its stop handle arrives once
/// it has connected.
fn spawn_bridge(
    spec: BridgeSpec,
    end_with_peers: bool,
) -> (Receiver<Arc<AtomicBool>>, JoinHandle<Result<Traffic, BridgeError>>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let thread = std::thread::spawn(move || {
        let mut bridge = Bridge::open(spec).unwrap_or_else(|e| panic!("opening: {e}"));
        let connected = bridge.connect(Duration::from_secs(20)).unwrap_or_else(|e| panic!("connecting: {e}"));
        assert!(connected, "terminated while connecting");
        tx.send(bridge.stop_handle()).expect("the test waits");
        bridge.run(end_with_peers)
    });
    (rx, thread)
}

fn frame_in_place(f: &mut RgbdFrame, sequence: u64) {
    f.header = Header::new(Topic::RgbdFrame, 1, sequence, 42, 1_000 + sequence);
    for (i, p) in f.rgb.iter_mut().enumerate() {
        *p = (i as u64 * 7 + sequence) as u8;
    }
    f.depth[17] = 0.5;
}

#[test]
fn frames_and_signals_cross_byte_for_byte_and_the_far_side_ends_with_its_peer() {
    let run = format!("bt{}", std::process::id());
    let port = free_port();
    let (a_spec, b_spec) = (spec(&run, "a", "b", port, true), spec(&run, "b", "a", port, false));
    // Host a's bridge sends frames; host b's receives them into b's domain and ends once a's
    // bridge is gone.
    let (a_stop, a_thread) = spawn_bridge(a_spec, false);
    let (b_connected, b) = spawn_bridge(b_spec, true);
    let stop_a = a_stop.recv().expect("a connected");
    b_connected.recv().expect("b connected");

    // A reader in b's domain, a writer in a's.
    let domain_a = Domain::new(&format!("{run}-a")).unwrap();
    let domain_b = Domain::new(&format!("{run}-b")).unwrap();
    let (node_a, node_b) = (domain_a.node("writer").unwrap(), domain_b.node("reader").unwrap());
    let reader =
        bus::Subscriber::<RgbdFrame>::new(&node_b, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).unwrap();
    let signals_b = LifecycleListener::new(&domain_b, &node_b).unwrap();
    let writer =
        bus::Publisher::<RgbdFrame>::new(&node_a, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).unwrap();
    let lifecycle_a = bus::Lifecycle::new(&domain_a, &node_a, 3).unwrap();
    let waiter = bus::Waiter::new(&domain_b).unwrap();
    let _attached = waiter.attach(&reader).unwrap();

    let mut expected = msgs::zeroed::<RgbdFrame>();
    let mut got = Vec::new();
    for sequence in 0..3 {
        writer.publish_in_place(|f| frame_in_place(f, sequence)).unwrap();
        frame_in_place(&mut expected, sequence);
        let deadline = Instant::now() + Duration::from_secs(20);
        let sample = loop {
            if let Some(s) = reader.receive().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "frame {sequence} did not arrive");
            assert_ne!(waiter.wait(Duration::from_millis(100)).unwrap(), Wake::Terminate);
        };
        assert!(
            msgs::bytes_of(&*sample) == msgs::bytes_of(&*expected),
            "frame {sequence} changed on the way"
        );
        got.push(sample.header.sequence);
    }
    assert_eq!(got, [0, 1, 2]);

    // A ready signal of a's process 3 reaches b's domain as process 3's.
    lifecycle_a.ready().unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let events = signals_b.wait(Duration::from_millis(100)).unwrap();
        if events.iter().any(|e| e.index == 3 && e.signal == Signal::Ready) {
            break;
        }
        assert!(Instant::now() < deadline, "the ready signal did not cross");
    }

    // a stops; b ends with it, having received the three frames.
    stop_a.store(true, Ordering::Relaxed);
    let traffic_a = a_thread.join().unwrap().unwrap();
    let traffic_b = b.join().unwrap().unwrap();
    let frame = std::mem::size_of::<RgbdFrame>() as u64;
    assert_eq!(traffic_a.sent[Topic::RgbdFrame.index()], (3, 3 * frame));
    assert_eq!(traffic_b.received[Topic::RgbdFrame.index()], (3, 3 * frame));
    assert!(traffic_a.signals_sent >= 1 && traffic_b.signals_received >= 1);
}

#[test]
fn a_message_of_another_schema_is_refused_naming_the_topic() {
    let run = format!("bs{}", std::process::id());
    let port = free_port();
    let (a_spec, b_spec) = (spec(&run, "a", "b", port, true), spec(&run, "b", "a", port, false));
    let (a_connected, a_thread) = spawn_bridge(a_spec, false);
    let (b_connected, b) = spawn_bridge(b_spec, true);
    a_connected.recv().expect("a connected");
    b_connected.recv().expect("b connected");
    let domain_a = Domain::new(&format!("{run}-a")).unwrap();
    let node_a = domain_a.node("writer").unwrap();
    let writer =
        bus::Publisher::<RgbdFrame>::new(&node_a, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).unwrap();
    writer
        .publish_in_place(|f| {
            frame_in_place(f, 0);
            f.header.schema = msgs::SCHEMA_VERSION + 1;
        })
        .unwrap();
    let e = b.join().unwrap().expect_err("refused").to_string();
    let version = msgs::SCHEMA_VERSION;
    let expected = format!(
        "a message from host a: reorient/rgbd_frame: message has schema version {}, this build speaks version {version}",
        version + 1
    );
    assert_eq!(e, expected);
    // b's bridge is gone: a, not ending with its peers, says so.
    let e = a_thread.join().unwrap().expect_err("peer left").to_string();
    assert_eq!(e, "host b left the run while this host's part of it was still running");
}
