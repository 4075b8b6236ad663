//! Two bridges joined over Zenoh on 127.0.0.1, each in its own iceoryx2 domain as two hosts
//! would be: messages arrive byte for byte over mutual TLS, lifecycle signals cross, bad bytes
//! are dropped and counted and a peer that keeps sending them is stopped, a bridge that ends
//! with its peers does, and a peer without a certificate, or with one that does not own a
//! topic, gets nothing in.

use std::net::TcpListener;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bridge::certs::{Deployment, files_in};
use bridge::outside::{self, Credentials};
use bridge::{Bridge, BridgeError, BridgeSpec, Grant, Security, Traffic};
use bus::{Domain, LifecycleListener, Signal, Sizes, Wake};
use msgs::{Header, RgbdFrame, Topic};

fn sizes(_: Topic) -> Sizes {
    Sizes { publishers: 2, subscribers: 4, nodes: 8, buffer: 4, history: 0 }
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Host `host`'s bridge: the listening host sends frames, the other receives them; over TLS
/// with the certificates in `certs`, else plain TCP.
/// How the two bridges are linked: plain TCP, or `quic`/`tls` with the certificates in a
/// directory.
#[derive(Clone, Copy)]
enum Link<'a> {
    Tcp,
    Authenticated(&'a str, &'a Path),
}

fn spec(run: &str, host: &str, peer: &str, port: u16, listens: bool, link: Link) -> BridgeSpec {
    let (scheme, certs) = match link {
        Link::Tcp => ("tcp", None),
        Link::Authenticated(scheme, dir) => (scheme, Some(dir)),
    };
    let endpoint = vec![format!("{scheme}/127.0.0.1:{port}")];
    let (listen, connect) = if listens { (endpoint, vec![]) } else { (vec![], endpoint) };
    let frames = vec![Topic::RgbdFrame];
    let (send, receive) = if listens { (frames.clone(), vec![]) } else { (vec![], frames.clone()) };
    let peer = if listens {
        Grant { host: peer.into(), sends: vec![], receives: frames }
    } else {
        Grant { host: peer.into(), sends: frames, receives: vec![] }
    };
    BridgeSpec {
        run: run.into(),
        host: host.into(),
        domain: format!("{run}-{host}"),
        listen,
        connect,
        security: certs.map_or(Security::LoopbackTcp, |dir| Security::Tls(files_in(dir, host))),
        send,
        receive,
        relay: if listens { vec![3] } else { vec![] },
        peers: vec![peer],
        sizes,
    }
}

/// A CA and certificates for hosts a and b, in a directory of their own.
fn certificates() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    Deployment::make("test", &["a", "b"]).unwrap().write(dir.path()).unwrap();
    dir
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

type Running = JoinHandle<Result<Traffic, BridgeError>>;

/// Host a's bridge (listening, sending frames, stopped by `stop_a`) and host b's (connecting,
/// receiving them, ending with a) of run `run`, both connected.
struct Pair {
    stop_a: Arc<AtomicBool>,
    a: Running,
    b: Running,
}

fn connected_pair(run: &str, port: u16, link: Link) -> Pair {
    let (a_stop, a) = spawn_bridge(spec(run, "a", "b", port, true, link), false);
    let (b_connected, b) = spawn_bridge(spec(run, "b", "a", port, false, link), true);
    let stop_a = a_stop.recv().expect("a connected");
    b_connected.recv().expect("b connected");
    Pair { stop_a, a, b }
}

fn frame_in_place(f: &mut RgbdFrame, sequence: u64) {
    f.header = Header::new(Topic::RgbdFrame, 1, sequence, 42, 1_000 + sequence);
    for (i, p) in f.rgb.iter_mut().enumerate() {
        *p = (i as u64 * 7 + sequence) as u8;
    }
    f.depth[17] = 0.5;
}

#[test]
fn frames_and_signals_cross_byte_for_byte_over_quic_and_the_far_side_ends_with_its_peer() {
    frames_and_signals_cross("quic", "bq");
}

#[test]
fn frames_and_signals_cross_byte_for_byte_over_tls() {
    frames_and_signals_cross("tls", "bt");
}

fn frames_and_signals_cross(scheme: &str, tag: &str) {
    let run = format!("{tag}{}", std::process::id());
    let port = free_port();
    let certs = certificates();
    // Host a's bridge sends frames; host b's receives them into b's domain and ends once a's
    // bridge is gone.
    let Pair { stop_a, a: a_thread, b } =
        connected_pair(&run, port, Link::Authenticated(scheme, certs.path()));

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

/// Waits until host `domain`'s listener sees process 3's ready signal: everything host a sent
/// before it has been handled by host b's bridge (one link, one queue, in order).
fn wait_for_ready(signals: &LifecycleListener) {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let events = signals.wait(Duration::from_millis(100)).unwrap();
        if events.iter().any(|e| e.index == 3 && e.signal == Signal::Ready) {
            return;
        }
        assert!(Instant::now() < deadline, "the ready signal did not cross");
    }
}

#[test]
fn messages_of_another_schema_are_dropped_and_counted_and_a_peer_that_keeps_sending_them_is_stopped() {
    let run = format!("bs{}", std::process::id());
    let port = free_port();
    let Pair { stop_a, a: a_thread, b } = connected_pair(&run, port, Link::Tcp);
    let domain_a = Domain::new(&format!("{run}-a")).unwrap();
    let domain_b = Domain::new(&format!("{run}-b")).unwrap();
    let (node_a, node_b) = (domain_a.node("writer").unwrap(), domain_b.node("reader").unwrap());
    let signals_b = LifecycleListener::new(&domain_b, &node_b).unwrap();
    let writer =
        bus::Publisher::<RgbdFrame>::new(&node_a, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).unwrap();
    let lifecycle_a = bus::Lifecycle::new(&domain_a, &node_a, 3).unwrap();
    // The bridge's subscriber holds 4 frames (`graph::sizes`) and a full one drops the oldest:
    // paced, every frame is taken before the next could push one out, even on a loaded machine.
    let pace = || std::thread::sleep(Duration::from_millis(50));
    let bad = |sequence: u64| {
        writer
            .publish_in_place(|f| {
                frame_in_place(f, sequence);
                f.header.schema = msgs::SCHEMA_VERSION + 1;
            })
            .unwrap();
        pace();
    };

    // One good frame, then bad ones short of the limit: the good one and the run go on.
    writer.publish_in_place(|f| frame_in_place(f, 0)).unwrap();
    pace();
    for sequence in 1..bridge::MAX_REFUSED {
        bad(sequence);
    }
    lifecycle_a.ready().unwrap();
    wait_for_ready(&signals_b);
    assert!(!b.is_finished(), "a bad message ended host b's bridge");

    // The limit: host a is stopped, and its frames, good or bad, no longer arrive.
    bad(bridge::MAX_REFUSED);
    writer.publish_in_place(|f| frame_in_place(f, bridge::MAX_REFUSED + 1)).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    stop_a.store(true, Ordering::Relaxed);
    let traffic_b = b.join().unwrap().expect("host b's bridge ends with its peer, not on bad bytes");
    assert_eq!(traffic_b.received[Topic::RgbdFrame.index()].0, 1, "{traffic_b}");
    assert_eq!(traffic_b.refused.get("a"), Some(&bridge::MAX_REFUSED), "{traffic_b}");
    assert_eq!(traffic_b.stopped, ["a"], "{traffic_b}");
    let line = traffic_b.to_string();
    assert!(
        line.contains(&format!("refused {0} failing the checks ({0} on host a's keys)", bridge::MAX_REFUSED)),
        "{line}"
    );
    assert!(line.contains("stopped taking messages from a"), "{line}");
    a_thread.join().unwrap().expect("a stops at its stop handle");
}

#[test]
fn over_quic_no_certificate_gets_in_and_a_host_may_put_only_its_own_topics() {
    no_one_else_gets_in("quic", "bqa");
}

#[test]
fn over_tls_no_certificate_gets_in_and_a_host_may_put_only_its_own_topics() {
    no_one_else_gets_in("tls", "bta");
}

fn no_one_else_gets_in(scheme: &str, tag: &str) {
    use zenoh::Wait;
    assert!(bridge::security::count_refusals(), "this test binary installs no other tracing subscriber");
    let run = format!("{tag}{}", std::process::id());
    let port = free_port();
    let dir = certificates();
    let Pair { stop_a, a: a_thread, b } = connected_pair(&run, port, Link::Authenticated(scheme, dir.path()));
    let endpoint = format!("{scheme}/127.0.0.1:{port}");
    let ca = dir.path().join("ca.pem");

    // Without a certificate, and trusting no CA: refused at the handshake.
    assert!(
        outside::connect(&endpoint, Credentials::CaOnly(&ca)).is_err(),
        "a peer without a certificate connected"
    );
    assert!(outside::connect(&endpoint, Credentials::None).is_err(), "a peer without TLS settings connected");
    // A certificate of another CA: refused too.
    let other = tempfile::tempdir().unwrap();
    Deployment::make("other", &["b"]).unwrap().write(other.path()).unwrap();
    let (certificate, key) = (&other.path().join("b.pem"), &other.path().join("b.key"));
    let foreign = Credentials::Certificate { ca: &ca, certificate, key };
    assert!(outside::connect(&endpoint, foreign).is_err(), "another CA's certificate connected");

    // Host b's own certificate, publishing what only host a may: the access control refuses it.
    let (certificate, key) = (&dir.path().join("b.pem"), &dir.path().join("b.key"));
    let own = Credentials::Certificate { ca: &ca, certificate, key };
    let intruder = outside::connect(&endpoint, own).expect("b's certificate connects");
    let frame_key = format!("reorient/{run}/topic/rgbd_frame");
    assert!(
        outside::put_when_matched(&intruder, &frame_key, &[0; 64], 3, Duration::from_secs(10)).unwrap(),
        "b's subscriber never showed"
    );
    let signal_key = format!("reorient/{run}/lifecycle/a");
    assert!(
        outside::put_when_matched(&intruder, &signal_key, &[3, 0, 0, 0, 0], 3, Duration::from_secs(10))
            .unwrap(),
        "b's subscriber never showed"
    );
    std::thread::sleep(Duration::from_millis(500));
    intruder.close().wait().unwrap();
    stop_a.store(true, Ordering::Relaxed);
    a_thread.join().unwrap().expect("a stops at its stop handle");
    let traffic_b = b.join().unwrap().expect("b ends with a");
    // Nothing reached host b, and host a's bridge counted the refusals.
    assert_eq!(traffic_b.received[Topic::RgbdFrame.index()].0, 0, "{traffic_b}");
    assert_eq!(traffic_b.signals_received, 0, "{traffic_b}");
    let refused = bridge::security::refusals();
    let puts = |key: &str| -> u64 {
        refused.iter().filter(|((_, kind, k), _)| kind == "Put" && k == key).map(|(_, n)| n).sum()
    };
    assert_eq!(puts(&frame_key), 3, "{refused:?}");
    assert_eq!(puts(&format!("reorient/{run}/lifecycle/a")), 3, "{refused:?}");
    // The hosts' own traffic passed the access control untouched.
    let own = [bridge::security::zenoh_id("a"), bridge::security::zenoh_id("b")];
    assert!(refused.keys().all(|(zid, _, _)| !own.contains(zid)), "{refused:?}");
}
