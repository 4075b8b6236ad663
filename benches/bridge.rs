//! One hop of an `rgbd_frame` (537 KB) to a subscriber on the same host through iceoryx2, and to
//! a subscriber on another host through the Zenoh bridge, in one criterion group so both come
//! from the same run.
//!
//! Both cases are measured the same way: this thread fills the frame as camera-replay does
//! ([`bus::Publisher::publish_in_place`]: loaned, zeroed in place, header written) and sends it;
//! a reader thread, asleep in its [`bus::Waiter`] as the graph's processes are, wakes, reads the
//! header and answers over a channel. One iteration is publish to answer.
//!
//! - `bridge_hop/iceoryx2`: publisher and reader in one domain (zero copy).
//! - `bridge_hop/zenoh_bridge`: the publisher in domain `a`, the reader in domain `b`; between
//!   them host a's bridge (its subscriber, a Zenoh put over TCP on 127.0.0.1) and host b's (the
//!   Zenoh subscriber, the checks, a copy into a loaned sample of domain b): two hosts as
//!   `launch.two-hosts.toml` runs them, on one machine.
//! - `bridge_hop/zenoh_bridge_quic`: the same over QUIC with mutual TLS and the access control
//!   on, as the shipped two-host file runs (certificates of a throw-away CA). Zenoh's `tls/`
//!   link is left out: it can lose a frame (docs/decisions.md), which stops a bench that waits
//!   for every one; `cargo run -p bridge --example link_soak` measures that.
//!
//! After the group, stderr gets p50 and p99 over 1,000 further hops per case and the ratios of
//! the p50s to iceoryx2's and of QUIC to TCP. Nothing random. The domains are `bh_<pid>...`, checked empty at the end.
//!
//! Run: `cargo bench --bench bridge -- --warm-up-time 1 --measurement-time 5`.

use std::net::TcpListener;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bridge::certs::{Deployment, files_in};
use bridge::{Bridge, BridgeSpec, Grant, Security};
use bus::{Domain, Publisher, Sizes, Subscriber, Waiter, Wake};
use criterion::{Criterion, criterion_group};
use msgs::{Header, RgbdFrame, Topic};

const SUMMARY_HOPS: usize = 1_000;

fn sizes(_: Topic) -> Sizes {
    Sizes { publishers: 2, subscribers: 4, nodes: 8, buffer: 4, history: 0 }
}

/// A reader of `domain`'s frames on its own thread, answering each frame's sequence number.
struct Reader {
    acks: Receiver<u64>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Reader {
    fn start(domain: String) -> Reader {
        let (tx, acks) = channel();
        let (ready_tx, ready) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || read(&domain, &tx, &ready_tx, &flag));
        ready.recv().expect("the reader subscribed");
        Reader { acks, stop, thread: Some(thread) }
    }
}

fn read(domain: &str, acks: &Sender<u64>, ready: &Sender<()>, stop: &AtomicBool) {
    let domain = Domain::new(domain).expect("domain");
    let node = domain.node("reader").expect("node");
    let frames =
        Subscriber::<RgbdFrame>::new(&node, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).expect("subscriber");
    let waiter = Waiter::new(&domain).expect("waiter");
    let _attached = waiter.attach(&frames).expect("attach");
    ready.send(()).expect("bench waits");
    while !stop.load(Ordering::Relaxed) {
        if waiter.wait(Duration::from_millis(50)).expect("wait") == Wake::Terminate {
            return;
        }
        while let Some(f) = frames.receive().expect("receive") {
            let _ = acks.send(f.header.sequence);
        }
    }
}

impl Drop for Reader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One host's bridge on a thread of its own; stopped when dropped.
struct HostBridge {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl HostBridge {
    fn start(spec: BridgeSpec) -> (Receiver<Arc<AtomicBool>>, JoinHandle<()>) {
        let (tx, rx) = channel();
        let thread = std::thread::spawn(move || {
            let mut bridge = Bridge::open(spec).expect("bridge");
            assert!(bridge.connect(Duration::from_secs(30)).expect("connect"));
            tx.send(bridge.stop_handle()).expect("bench waits");
            bridge.run(true).expect("bridge run");
        });
        (rx, thread)
    }
}

impl Drop for HostBridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Hosts a and b of run `run`, joined on a free port: a sends frames, b receives them; over
/// QUIC with the certificates in `certs`, else plain TCP.
fn two_host_bridges(run: &str, certs: Option<&std::path::Path>) -> [HostBridge; 2] {
    let port = TcpListener::bind("127.0.0.1:0").expect("a free port").local_addr().expect("port").port();
    let scheme = if certs.is_some() { "quic" } else { "tcp" };
    let endpoint = vec![format!("{scheme}/127.0.0.1:{port}")];
    let frames = vec![Topic::RgbdFrame];
    let spec = |host: &str, peer: &str| BridgeSpec {
        run: run.into(),
        host: host.into(),
        domain: format!("{run}-{host}"),
        listen: if host == "a" { endpoint.clone() } else { vec![] },
        connect: if host == "b" { endpoint.clone() } else { vec![] },
        security: certs.map_or(Security::LoopbackTcp, |dir| Security::Tls(files_in(dir, host))),
        send: if host == "a" { frames.clone() } else { vec![] },
        receive: if host == "b" { frames.clone() } else { vec![] },
        relay: vec![],
        peers: vec![if host == "a" {
            Grant { host: peer.into(), sends: vec![], receives: frames.clone() }
        } else {
            Grant { host: peer.into(), sends: frames.clone(), receives: vec![] }
        }],
        sizes,
    };
    let (a_ready, a) = HostBridge::start(spec("a", "b"));
    let (b_ready, b) = HostBridge::start(spec("b", "a"));
    let a = HostBridge { stop: a_ready.recv().expect("a connected"), thread: Some(a) };
    let b = HostBridge { stop: b_ready.recv().expect("b connected"), thread: Some(b) };
    // b first: a then stops a bridge whose peer is already gone, which it ends with.
    [b, a]
}

struct Hop {
    publisher: Publisher<RgbdFrame>,
    reader: Reader,
    sequence: u64,
}

impl Hop {
    fn send(&mut self) {
        let sequence = self.sequence;
        self.sequence += 1;
        self.publisher
            .publish_in_place(|f| f.header = Header::new(Topic::RgbdFrame, 1, sequence, 0, 0))
            .expect("publish");
        let got = self.reader.acks.recv_timeout(Duration::from_secs(30)).expect("the frame arrived");
        assert_eq!(got, sequence, "frames arrive in order, none lost");
    }
}

fn percentiles(hop: &mut Hop, n: usize) -> (Duration, Duration) {
    let mut hops: Vec<Duration> = (0..n)
        .map(|_| {
            let start = Instant::now();
            hop.send();
            start.elapsed()
        })
        .collect();
    hops.sort();
    (hops[n / 2], hops[n * 99 / 100])
}

fn bridge_hop(c: &mut Criterion) {
    let run = format!("bh{}", std::process::id());
    let local = Domain::new(&run).expect("domain");
    let (a, b) = (Domain::new(&format!("{run}-a")).expect("a"), Domain::new(&format!("{run}-b")).expect("b"));
    let mut group = c.benchmark_group("bridge_hop");
    let mut p50 = Vec::new();
    let mut summary = Vec::new();
    let certs = tempfile::tempdir().expect("a directory for certificates");
    Deployment::make("bench", &["a", "b"]).expect("certificates").write(certs.path()).expect("written");
    for case in ["iceoryx2", "zenoh_bridge", "zenoh_bridge_quic"] {
        let (bridges, reader_domain, writer_domain) = match case {
            "iceoryx2" => (None, &local, &local),
            "zenoh_bridge" => (Some(two_host_bridges(&run, None)), &b, &a),
            _ => (Some(two_host_bridges(&run, Some(certs.path()))), &b, &a),
        };
        let node = writer_domain.node("writer").expect("node");
        let publisher =
            Publisher::<RgbdFrame>::new(&node, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).expect("publisher");
        let reader = Reader::start(reader_domain.name().to_string());
        let mut hop = Hop { publisher, reader, sequence: 0 };
        group.bench_function(case, |bench| bench.iter(|| hop.send()));
        let (median, p99) = percentiles(&mut hop, SUMMARY_HOPS);
        summary.push(format!("{case}: p50 {:.1} µs, p99 {:.1} µs", us(median), us(p99)));
        p50.push(median);
        drop(hop);
        drop(node);
        drop(bridges);
    }
    group.finish();
    eprintln!(
        "\nbridge_hop, one {} B rgbd_frame to a subscriber ({SUMMARY_HOPS} hops each):",
        size_of::<RgbdFrame>()
    );
    summary.iter().for_each(|line| eprintln!("  {line}"));
    let ratio = |i: usize, j: usize| p50[i].as_secs_f64() / p50[j].as_secs_f64();
    eprintln!("  zenoh_bridge / iceoryx2 at p50: {:.1}x", ratio(1, 0));
    eprintln!("  zenoh_bridge_quic / zenoh_bridge at p50: {:.2}x", ratio(2, 1));
    for d in [&local, &a, &b] {
        let left = d.leftovers();
        assert!(left.is_empty(), "domain {} left files behind: {left:?}", d.name());
    }
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

criterion_group!(benches, bridge_hop);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
