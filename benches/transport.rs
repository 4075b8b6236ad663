//! One hop of an `rgbd_frame` (a 537 KB [`msgs::RgbdFrame`]) through iceoryx2 versus the same
//! bytes through a Unix domain socket, in one criterion group so both come from the same run.
//!
//! A hop is measured as a ping-pong with an echo *process* (this bench binary again, started with
//! `--echo`): a frame goes there, the same kind of frame comes back, one hop is half a round
//! trip. Criterion reports round trips (two hops):
//!
//! - `transport/{poll,wake}/iceoryx2_header`: the publisher loans a sample, writes the header
//!   (sequence number, send time) and sends; the subscriber reads the header. Zero copy: the
//!   other 537 KB are never touched.
//! - `…/iceoryx2_frame`: the publisher fills the whole frame as camera-replay does,
//!   [`bus::publish_in_place`] zeroing the sample in place and 537 KB of pixels copied in: what
//!   writing a frame costs the producer (the subscriber still reads the header only).
//! - `…/uds`: the header written into a ready 537 KB buffer, the buffer written to a
//!   `UnixStream` with `write_all` and read on the other side with `read_exact` (a copy into the
//!   kernel and one out); the echo writes the same bytes back.
//!
//! Waiting is the same for both transports within a mode:
//! - `poll`: busy polling (iceoryx2 `receive` in a spin loop; the socket non-blocking, `read` and
//!   `write` retried on `WouldBlock`): the transport alone, both cores spinning.
//! - `wake`: sleeping until woken (an iceoryx2 event service per direction, notified after each
//!   send as `bus::Publisher` does; the socket blocking): what the graph's processes do.
//!
//! After the group, stderr gets p50 and p99 of one hop over 2,000 further round trips per case
//! and, per mode, the ratio of the p50s, UDS / iceoryx2 (the target: at least 20x). Nothing
//! random: the pixels are a fixed pattern. The run has its own iceoryx2 domain,
//! `transport_<pid>`, checked empty at the end.
//!
//! Run: `cargo bench --bench transport -- --warm-up-time 1 --measurement-time 5`.

use std::hint::spin_loop;
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::Domain;
use criterion::{Criterion, criterion_group};
use iceoryx2::port::{listener::Listener, notifier::Notifier, publisher::Publisher, subscriber::Subscriber};
use iceoryx2::prelude::*;
use msgs::{FRAME_WIDTH, Header, RgbdFrame, Topic};
use pipeline::clock::now_ns;

/// The sequence number that tells an echo process to exit.
const STOP: u64 = u64::MAX;
/// Round trips per case behind the summary line.
const SUMMARY_ROUND_TRIPS: usize = 2_000;

#[derive(Clone, Copy, PartialEq)]
enum Wait {
    Poll,
    Wake,
}

#[derive(Clone, Copy, PartialEq)]
enum Case {
    Iceoryx2Header,
    Iceoryx2Frame,
    Uds,
}

impl Wait {
    const ALL: [Wait; 2] = [Wait::Poll, Wait::Wake];

    fn name(self) -> &'static str {
        match self {
            Wait::Poll => "poll",
            Wait::Wake => "wake",
        }
    }

    fn parse(s: &str) -> Wait {
        Wait::ALL.into_iter().find(|w| w.name() == s).expect("wait mode")
    }
}

impl Case {
    const ALL: [Case; 3] = [Case::Iceoryx2Header, Case::Iceoryx2Frame, Case::Uds];

    fn name(self) -> &'static str {
        match self {
            Case::Iceoryx2Header => "iceoryx2_header",
            Case::Iceoryx2Frame => "iceoryx2_frame",
            Case::Uds => "uds",
        }
    }

    fn parse(s: &str) -> Case {
        Case::ALL.into_iter().find(|c| c.name() == s).expect("case")
    }
}

fn header(sequence: u64) -> Header {
    Header::new(Topic::RgbdFrame, 0, sequence, 0, now_ns())
}

/// A frame with a fixed pattern of pixels.
fn pattern() -> Box<RgbdFrame> {
    let mut frame = msgs::zeroed::<RgbdFrame>();
    frame.header = header(0);
    frame.rgb.iter_mut().enumerate().for_each(|(i, c)| *c = i as u8);
    frame.depth.iter_mut().enumerate().for_each(|(i, z)| *z = 0.5 + (i / FRAME_WIDTH) as f32 * 1e-3);
    frame
}

/// The service of one direction (`ping` or `pong`) of one case.
fn service(case: Case, wait: Wait, direction: &str) -> String {
    format!("transport/{}/{}/{direction}", wait.name(), case.name())
}

/// One side's iceoryx2 ports: frames go out on one service and come in on the other; each has
/// an event service that its sender notifies after each send (used in [`Wait::Wake`] only).
struct Ports {
    publisher: Publisher<ipc::Service, RgbdFrame, ()>,
    subscriber: Subscriber<ipc::Service, RgbdFrame, ()>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    /// What [`Case::Iceoryx2Frame`] copies into each sample.
    pixels: Box<RgbdFrame>,
}

impl Ports {
    fn open(node: &Node<ipc::Service>, outgoing: &str, incoming: &str) -> Ports {
        // Sized as the graph sizes its rgbd_frame service.
        let sizes = graph::sizes(Topic::RgbdFrame);
        let frames = |name: &str| {
            node.service_builder(&name.try_into().expect("service name"))
                .publish_subscribe::<RgbdFrame>()
                .max_publishers(sizes.publishers)
                .max_subscribers(sizes.subscribers)
                .max_nodes(sizes.nodes)
                .subscriber_max_buffer_size(sizes.buffer)
                .history_size(sizes.history)
                .open_or_create()
                .expect("frame service")
        };
        let events = |name: &str| {
            let name = format!("{name}/ready");
            node.service_builder(&name.as_str().try_into().expect("service name"))
                .event()
                .open_or_create()
                .expect("event service")
        };
        Ports {
            publisher: frames(outgoing).publisher_builder().create().expect("publisher"),
            subscriber: frames(incoming).subscriber_builder().create().expect("subscriber"),
            notifier: events(outgoing).notifier_builder().create().expect("notifier"),
            listener: events(incoming).listener_builder().create().expect("listener"),
            pixels: pattern(),
        }
    }

    fn send(&self, case: Case, wait: Wait, sequence: u64) {
        if case == Case::Iceoryx2Header {
            let mut sample = self.publisher.loan_uninit().expect("loan");
            let frame = sample.payload_mut().as_mut_ptr();
            // SAFETY: the loaned memory lies in a shared-memory segment, which the kernel zeroes
            // when it is created and which then only ever holds earlier frames: every byte is
            // initialised, and any bytes are a valid `RgbdFrame` (`msgs::Zeroable`: integers and
            // floats only). Only the header is written, in place.
            let sample = unsafe {
                (&raw mut (*frame).header).write(header(sequence));
                sample.assume_init()
            };
            sample.send().expect("send");
        } else {
            bus::publish_in_place(&self.publisher, Topic::RgbdFrame, |f| {
                f.rgb.copy_from_slice(&self.pixels.rgb);
                f.depth.copy_from_slice(&self.pixels.depth);
                f.header = header(sequence);
            })
            .expect("send");
        }
        if wait == Wait::Wake {
            self.notifier.notify().expect("notify");
        }
    }

    /// The header of the next frame, read in shared memory.
    fn receive(&self, wait: Wait) -> Header {
        loop {
            if let Some(sample) = self.subscriber.receive().expect("receive") {
                sample.header.check(Topic::RgbdFrame).expect("header");
                return sample.header;
            }
            match wait {
                Wait::Poll => spin_loop(),
                Wait::Wake => {
                    self.listener.blocking_wait(|_| {}).expect("wait");
                }
            }
        }
    }
}

/// `write_all`; on a non-blocking socket ([`Wait::Poll`]) it spins while the socket is full.
fn write_all(stream: &mut UnixStream, wait: Wait, mut bytes: &[u8]) {
    if wait == Wait::Wake {
        stream.write_all(bytes).expect("write");
        return;
    }
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(n) => bytes = &bytes[n..],
            Err(e) if e.kind() == ErrorKind::WouldBlock => spin_loop(),
            Err(e) => panic!("write: {e}"),
        }
    }
}

/// `read_exact`; on a non-blocking socket it spins while the socket is empty. False at the end
/// of the stream.
fn read_exact(stream: &mut UnixStream, wait: Wait, mut bytes: &mut [u8]) -> bool {
    if wait == Wait::Wake {
        return stream.read_exact(bytes).is_ok();
    }
    while !bytes.is_empty() {
        match stream.read(bytes) {
            Ok(0) => return false,
            Ok(n) => bytes = &mut bytes[n..],
            Err(e) if e.kind() == ErrorKind::WouldBlock => spin_loop(),
            Err(e) => panic!("read: {e}"),
        }
    }
    true
}

/// The echo process, `<bench binary> --echo <case> <wait> <domain name or socket path>`,
/// waited for when dropped.
struct Echo(Child);

impl Echo {
    fn spawn(case: Case, wait: Wait, place: &str) -> Echo {
        let mut child = Command::new(std::env::current_exe().expect("bench binary"))
            .args(["--echo", case.name(), wait.name(), place])
            .stdout(Stdio::piped())
            .spawn()
            .expect("echo process");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout")).read_line(&mut line).expect("ready");
        assert_eq!(line.trim(), "ready", "the echo process did not start");
        Echo(child)
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        let status = self.0.wait().expect("echo process");
        assert!(status.success(), "echo process: {status}");
    }
}

/// The benchmarking side of a ping-pong.
enum Pinger {
    // Field order is drop order. The iceoryx2 echo, sent STOP, is waited for while the ports
    // still exist (a publisher's unread samples go with it); the socket echo exits at the end
    // of the stream, so the stream goes first.
    Iceoryx2 { _echo: Echo, ports: Box<Ports>, case: Case, wait: Wait, sequence: u64 },
    Uds { stream: UnixStream, _echo: Echo, wait: Wait, frame: Vec<u8>, back: Vec<u8>, sequence: u64 },
}

impl Pinger {
    fn new(case: Case, wait: Wait, domain: &Domain, node: &Node<ipc::Service>) -> Pinger {
        if case != Case::Uds {
            let ports =
                Box::new(Ports::open(node, &service(case, wait, "ping"), &service(case, wait, "pong")));
            let echo = Echo::spawn(case, wait, domain.name());
            return Pinger::Iceoryx2 { _echo: echo, ports, case, wait, sequence: 0 };
        }
        let dir = tempfile::tempdir().expect("socket directory");
        let path = dir.path().join("frames.sock");
        let listener = UnixListener::bind(&path).expect("bind");
        let echo = Echo::spawn(case, wait, path.to_str().expect("UTF-8 path"));
        let (stream, _) = listener.accept().expect("accept");
        stream.set_nonblocking(wait == Wait::Poll).expect("socket mode");
        let frame = msgs::bytes_of(&*pattern()).to_vec();
        let back = vec![0; frame.len()];
        Pinger::Uds { stream, _echo: echo, wait, frame, back, sequence: 0 }
    }

    fn round_trip(&mut self) {
        match self {
            Pinger::Iceoryx2 { ports, case, wait, sequence, .. } => {
                *sequence += 1;
                ports.send(*case, *wait, *sequence);
                assert_eq!(ports.receive(*wait).sequence, *sequence);
            }
            Pinger::Uds { stream, wait, frame, back, sequence, .. } => {
                *sequence += 1;
                frame[..size_of::<Header>()].copy_from_slice(msgs::bytes_of(&header(*sequence)));
                write_all(stream, *wait, frame);
                assert!(read_exact(stream, *wait, back), "the echo process closed the socket");
                assert_eq!(msgs::header_of(back).expect("header").sequence, *sequence);
            }
        }
    }
}

impl Drop for Pinger {
    fn drop(&mut self) {
        if let Pinger::Iceoryx2 { ports, case, wait, .. } = self {
            ports.send(*case, *wait, STOP);
        }
    }
}

/// The echo process's loop: sends back what it receives until told to stop.
fn echo(args: &[String]) {
    let [case, wait, place] = args else { panic!("--echo <case> <wait> <place>, got {args:?}") };
    let (case, wait) = (Case::parse(case), Wait::parse(wait));
    if case == Case::Uds {
        let mut stream = UnixStream::connect(place).expect("connect");
        stream.set_nonblocking(wait == Wait::Poll).expect("socket mode");
        println!("ready");
        let mut frame = vec![0; size_of::<RgbdFrame>()];
        while read_exact(&mut stream, wait, &mut frame) {
            msgs::header_of(&frame).expect("header").check(Topic::RgbdFrame).expect("header");
            write_all(&mut stream, wait, &frame);
        }
        return;
    }
    let domain = Domain::new(place).expect("domain");
    let node = domain.node("echo").expect("node");
    let ports = Ports::open(&node, &service(case, wait, "pong"), &service(case, wait, "ping"));
    println!("ready");
    loop {
        let sequence = ports.receive(wait).sequence;
        if sequence == STOP {
            return;
        }
        ports.send(case, wait, sequence);
    }
}

/// p50 and p99 of one hop (half a round trip) over `n` round trips.
fn hop_percentiles(pinger: &mut Pinger, n: usize) -> (Duration, Duration) {
    let mut hops: Vec<Duration> = (0..n)
        .map(|_| {
            let start = Instant::now();
            pinger.round_trip();
            start.elapsed() / 2
        })
        .collect();
    hops.sort();
    (hops[n / 2], hops[n * 99 / 100])
}

fn transport(c: &mut Criterion) {
    let domain = Domain::new(&format!("transport_{}", std::process::id())).expect("domain");
    let node = domain.node("bench").expect("node");
    let mut group = c.benchmark_group("transport");
    let mut summary = Vec::new();
    for wait in Wait::ALL {
        let mut p50 = Vec::new();
        for case in Case::ALL {
            let mut pinger = Pinger::new(case, wait, &domain, &node);
            group.bench_function(format!("{}/{}", wait.name(), case.name()), |b| {
                b.iter(|| pinger.round_trip())
            });
            let (median, p99) = hop_percentiles(&mut pinger, SUMMARY_ROUND_TRIPS);
            summary.push(format!(
                "{} {}: hop p50 {:.2} µs, p99 {:.2} µs",
                wait.name(),
                case.name(),
                us(median),
                us(p99)
            ));
            p50.push(median);
        }
        let [header, frame, uds] = p50[..] else { unreachable!() };
        summary.push(format!(
            "{}: iceoryx2 {:.2} µs, UDS {:.2} µs, ratio {:.1}x; iceoryx2 filling all 537 KB {:.2} µs, ratio {:.1}x",
            wait.name(),
            us(header),
            us(uds),
            uds.as_secs_f64() / header.as_secs_f64(),
            us(frame),
            uds.as_secs_f64() / frame.as_secs_f64(),
        ));
    }
    group.finish();
    drop(node);
    eprintln!(
        "\ntransport, one hop of a {} B rgbd_frame ({SUMMARY_ROUND_TRIPS} round trips each):",
        size_of::<RgbdFrame>()
    );
    summary.iter().for_each(|line| eprintln!("  {line}"));
    let left = domain.leftovers();
    assert!(left.is_empty(), "domain {} left files behind: {left:?}", domain.name());
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

criterion_group!(benches, transport);

/// `criterion_main!`, plus the echo process's entry.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).is_some_and(|a| a == "--echo") {
        return echo(&args[2..]);
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
