//! A soak of one bridge link: hosts a and b in one process, joined on 127.0.0.1 over `tcp`,
//! `tls` or `quic` (mutual TLS with a throw-away CA), and 537 KB frames sent one at a time, each
//! waited for at b. A frame that has not arrived within 2 s is a stall: it is waited for another
//! 60 s, and the soak ends if it never comes. Prints the hops, the time and the stalls.
//!
//! Run: `cargo run -p bridge --example link_soak -- quic 20000`

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use bridge::certs::{Deployment, files_in};
use bridge::{Bridge, BridgeSpec, Grant, Security};
use bus::{Domain, Publisher, Sizes, Subscriber, Waiter, Wake};
use msgs::{Header, RgbdFrame, Topic};

fn sizes(_: Topic) -> Sizes {
    Sizes { publishers: 2, subscribers: 4, nodes: 8, buffer: 4, history: 0 }
}

/// A bridge on a thread of its own; its stop handle arrives once it has connected (which needs
/// the other host's bridge started too).
fn start(spec: BridgeSpec) -> Receiver<Arc<AtomicBool>> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let mut bridge = Bridge::open(spec).expect("bridge");
        assert!(bridge.connect(Duration::from_secs(30)).expect("connect"));
        tx.send(bridge.stop_handle()).expect("main waits");
        let traffic = bridge.run(true).expect("bridge run");
        eprintln!("{traffic}");
    });
    rx
}

/// Answers the sequence number of every frame that reaches `domain`.
fn read(domain: String, acks: Sender<u64>, ready: Sender<()>) {
    let domain = Domain::new(&domain).expect("domain");
    let node = domain.node("reader").expect("node");
    let frames = Subscriber::<RgbdFrame>::new(&node, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).expect("sub");
    let waiter = Waiter::new(&domain).expect("waiter");
    let _attached = waiter.attach(&frames).expect("attach");
    ready.send(()).expect("main waits");
    while waiter.wait(Duration::from_millis(50)).expect("wait") != Wake::Terminate {
        while let Some(f) = frames.receive().expect("receive") {
            let _ = acks.send(f.header.sequence);
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let scheme = args.next().unwrap_or_else(|| "quic".into());
    assert!(["tcp", "tls", "quic"].contains(&scheme.as_str()), "the link: tcp, tls or quic");
    let hops: u64 = args.next().map_or(20_000, |n| n.parse().expect("a number of hops"));
    let run = format!("ls{}", std::process::id());
    let certs = tempfile::tempdir().expect("a directory for certificates");
    Deployment::make("soak", &["a", "b"]).expect("certificates").write(certs.path()).expect("written");
    let port = std::net::TcpListener::bind("127.0.0.1:0").expect("port").local_addr().expect("port").port();
    let endpoint = vec![format!("{scheme}/127.0.0.1:{port}")];
    let frames = vec![Topic::RgbdFrame];
    let spec = |host: &str, peer: &str| {
        let sends = host == "a";
        BridgeSpec {
            run: run.clone(),
            host: host.into(),
            domain: format!("{run}-{host}"),
            listen: if sends { endpoint.clone() } else { vec![] },
            connect: if sends { vec![] } else { endpoint.clone() },
            security: if scheme == "tcp" {
                Security::LoopbackTcp
            } else {
                Security::Tls(files_in(certs.path(), host))
            },
            send: if sends { frames.clone() } else { vec![] },
            receive: if sends { vec![] } else { frames.clone() },
            relay: vec![],
            peers: vec![Grant {
                host: peer.into(),
                sends: if sends { vec![] } else { frames.clone() },
                receives: if sends { frames.clone() } else { vec![] },
            }],
            sizes,
        }
    };
    let starting = [start(spec("a", "b")), start(spec("b", "a"))];
    let stops = starting.map(|connected| connected.recv().expect("connected"));
    let (ack_tx, acks) = channel();
    let (ready_tx, ready) = channel();
    let reader_domain = format!("{run}-b");
    std::thread::spawn(move || read(reader_domain, ack_tx, ready_tx));
    ready.recv().expect("the reader subscribed");
    let domain = Domain::new(&format!("{run}-a")).expect("domain");
    let node = domain.node("writer").expect("node");
    let publisher =
        Publisher::<RgbdFrame>::new(&node, Topic::RgbdFrame, sizes(Topic::RgbdFrame)).expect("pub");
    let (started, mut stalls, mut sent) = (Instant::now(), 0, 0);
    for sequence in 0..hops {
        let hop = Instant::now();
        publisher
            .publish_in_place(|f| f.header = Header::new(Topic::RgbdFrame, 1, sequence, 0, 0))
            .expect("publish");
        sent += 1;
        if acks.recv_timeout(Duration::from_secs(2)).is_err() {
            stalls += 1;
            let late = acks.recv_timeout(Duration::from_secs(60));
            eprintln!("hop {sequence}: stalled; after {:.1} s: {late:?}", hop.elapsed().as_secs_f64());
            if late.is_err() {
                break;
            }
        }
    }
    println!(
        "link_soak {scheme}: {sent} of {hops} hops in {:.1} s, {stalls} stalls",
        started.elapsed().as_secs_f64()
    );
    stops.iter().for_each(|s| s.store(true, Ordering::Relaxed));
    std::thread::sleep(Duration::from_millis(500));
}
