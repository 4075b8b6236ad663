//! live: the graph's Foxglove views, served over Foxglove's WebSocket protocol while the graph
//! runs, so that Foxglove (Open connection, Foxglove WebSocket) shows the run as it happens.
//!
//! The channels are the recorder's Foxglove views, the very same topics, schemas and messages
//! (`record::views`: the Foxglove SDK's schemas in protobuf, our outcome and motion plan in JSON
//! with their JSON Schemas): the camera's images and depth, perception's
//! mask and heightmap, the grasps, the sampled poses, the transforms, the motion plans, the
//! outcomes and the `/scene` each scene truth regenerates. Each message is logged at the time
//! this process received it on the graph's shared monotonic clock, as the recorder's MCAP
//! `log_time` is; the messages' own timestamps are their frame's capture time.
//!
//! `--bind host:port` (port 0: any free port); once listening, one line on stderr says where,
//! `live: Foxglove WebSocket on ws://host:port`, and the process reports ready. The server speaks
//! the foxglove crate's subprotocol, `foxglove.sdk.v1` (Foxglove's WebSocket protocol, as the
//! Foxglove app asks for it). On a graph across hosts it runs on one host, and subscribes there
//! to every topic: the bridges bring it those published on the others.
//!
//! A client that subscribes to a view gets the latest message of it at once (the `/scene` of
//! the episode under way, the last frame), then every new one: views come once per episode or
//! step, and a client that connects mid-episode would otherwise see nothing until the next.
//!
//! Costs: every subscriber is drained as soon as it is notified, whether anyone watches or not
//! (a full subscriber buffer would make the graph's publishers wait). With nobody watching, a
//! message costs its receive and one copy of its bytes into the per-topic slot that keeps the
//! latest (a memcpy, well under a millisecond for a frame); nothing is converted. A view is
//! converted only while a client is subscribed to it, and then only the subscribed views of a
//! message are built, on a thread of its own, from a copy of the message.
//!
//! What a slow client loses: if the converter is still busy with earlier messages (the `/scene`
//! view regenerates a whole scene), a watched message is not converted, and the count of such
//! messages is printed at exit. Views a client cannot take in time are dropped by the Foxglove
//! server (oldest first, once the client's backlog of `--backlog` messages is full; the crate
//! does not count them). Neither slows the graph nor touches the recording, which stays the
//! lossless record of the run: the live view is for watching.
//!
//! On SIGTERM the subscribers are drained once more, the converter finishes what it holds, and
//! the process prints how many messages it saw and how many views it sent, and exits 0.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context as _;
use bus::RawSubscriber;
use clap::Parser;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use graph::{Process, Wake};
use msgs::Topic;
use pipeline::clock::now_ns;
use record::views::{View, Views};

#[derive(Parser)]
#[command(about = "The live view: the graph's Foxglove views over WebSocket (`reorient launch --live`)")]
struct Args {
    /// Where to listen, host:port (port 0: any free port; the chosen one is printed).
    #[arg(long, default_value = "127.0.0.1:8765")]
    bind: String,
    /// Messages the server queues per client before it drops the oldest: bounds the memory a
    /// slow client can hold (a camera frame's views are about 0.5 MB).
    #[arg(long, default_value_t = 64)]
    backlog: usize,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("live", || run(&args))
}

/// Work waiting for the converter at most; beyond it a message is counted and not shown.
const QUEUE: usize = 16;

/// One message copied out of shared memory, with when it was received.
#[derive(Clone, Default)]
struct Job {
    topic: Option<Topic>,
    log_time_ns: u64,
    data: Vec<u8>,
}

/// What the converter thread is asked to do.
enum Work {
    /// Convert the message's watched views and log them.
    Message(Job),
    /// A client subscribed to the view: log the view of the latest message of its topics.
    Subscribed(View),
    /// The process ends: stop after the work queued before.
    End,
}

/// The view channels in `View::ALL` order, shared by the drain (has anyone subscribed?) and the
/// converter (log).
type Channels = Arc<[Arc<RawChannel>]>;

/// The latest message of each topic (`Topic::ALL` order), for a client that subscribes later.
type Latest = Arc<Mutex<Vec<Job>>>;

/// What the process did, printed at exit.
#[derive(Default)]
struct Counts {
    seen: AtomicU64,
    /// Copied out for the converter (some view of theirs was watched).
    watched: AtomicU64,
    /// Watched, but the converter's queue was full (also subscriptions it could not answer
    /// with the latest view).
    skipped: AtomicU64,
    sent: AtomicU64,
}

/// Tells the converter about each new subscription, so that it sends the view's latest message.
struct OnSubscribe {
    to_converter: SyncSender<Work>,
    counts: Arc<Counts>,
}

impl ServerListener for OnSubscribe {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        let Some(view) = View::ALL.into_iter().find(|v| v.topic() == channel.topic()) else { return };
        // Called on the server's task, which must not block: a full queue skips the replay, and
        // the view's next message comes as usual.
        if self.to_converter.try_send(Work::Subscribed(view)).is_err() {
            self.counts.skipped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// `host:port`, the host as given (IPv6 in brackets), the port a number.
fn host_port(bind: &str) -> anyhow::Result<(&str, u16)> {
    let (host, port) =
        bind.rsplit_once(':').with_context(|| format!("--bind {bind:?}: expected host:port"))?;
    let port = port.parse().with_context(|| format!("--bind {bind:?}: port {port:?} is not 0 to 65535"))?;
    if host.is_empty() {
        anyhow::bail!("--bind {bind:?}: no host");
    }
    Ok((host, port))
}

/// Every view's channel in `context`, as the recorder declares them in its MCAP file.
fn channels(context: &Arc<Context>) -> anyhow::Result<Channels> {
    View::ALL
        .iter()
        .map(|view| {
            let schema = view.schema();
            let schema = Schema::new(schema.name, schema.encoding, schema.data);
            ChannelBuilder::new(view.topic())
                .context(context)
                .message_encoding(view.message_encoding())
                .schema(schema)
                .build_raw()
                .with_context(|| format!("creating channel {}", view.topic()))
        })
        .collect()
}

/// Whether a client is subscribed to `view`.
fn watched(channels: &[Arc<RawChannel>], view: View) -> bool {
    channels[view.index()].has_sinks()
}

/// The drain's side: what it needs to keep the latest messages and hand the watched ones to
/// the converter.
struct Drain<'a> {
    channels: &'a [Arc<RawChannel>],
    to_converter: &'a SyncSender<Work>,
    latest: &'a Mutex<Vec<Job>>,
    counts: &'a Counts,
}

impl Drain<'_> {
    /// Receives every waiting sample of `sub`, keeps the last and hands a copy of those with a
    /// watched view to the converter. Returns how many it received, or that the converter is
    /// gone (its error, if any, is its join's).
    fn drain(&self, sub: &RawSubscriber) -> anyhow::Result<Result<usize, Disconnected>> {
        let topic = sub.topic();
        let views = View::of(topic);
        let mut n = 0;
        while let Some(sample) = sub.receive()? {
            n += 1;
            self.counts.seen.fetch_add(1, Ordering::Relaxed);
            if views.is_empty() {
                continue;
            }
            let log_time_ns = now_ns();
            let bytes = sample.bytes();
            {
                // Only the converter shares the lock, for one copy when a client subscribes.
                let mut latest = self.latest.lock().unwrap_or_else(PoisonError::into_inner);
                let slot = &mut latest[topic.index()];
                slot.topic = Some(topic);
                slot.log_time_ns = log_time_ns;
                slot.data.clear();
                slot.data.extend_from_slice(bytes);
            }
            if !views.iter().any(|&v| watched(self.channels, v)) {
                continue;
            }
            self.counts.watched.fetch_add(1, Ordering::Relaxed);
            let job = Job { topic: Some(topic), log_time_ns, data: bytes.to_vec() };
            // Back to shared memory at once: a sample is never held while the converter works.
            drop(sample);
            match self.to_converter.try_send(Work::Message(job)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    self.counts.skipped.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => return Ok(Err(Disconnected)),
            }
        }
        Ok(Ok(n))
    }
}

/// The converter thread hung up (after an error, which its join returns).
struct Disconnected;

/// Does the work it is given until told to end.
fn convert(
    work: Receiver<Work>,
    channels: Channels,
    latest: Latest,
    counts: Arc<Counts>,
) -> anyhow::Result<()> {
    let mut views = Views::new();
    let mut show = |job: &Job, wanted: &dyn Fn(View) -> bool| -> anyhow::Result<()> {
        let Some(topic) = job.topic else { return Ok(()) };
        let shown = views
            .convert_wanted(topic, &job.data, wanted)
            .with_context(|| format!("{}: a message this build cannot read", topic.service_name()))?;
        for (view, data) in shown {
            let channel = &channels[view.index()];
            // A client may have unsubscribed meanwhile; the channel would drop it, uncounted.
            if channel.has_sinks() {
                channel.log_with_meta(&data, PartialMetadata { log_time: Some(job.log_time_ns) });
                counts.sent.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    };
    for work in work {
        match work {
            Work::Message(job) => show(&job, &|v| watched(&channels, v))?,
            Work::Subscribed(view) => {
                // Every client of the view gets it again, not only the new one: the server has a
                // single sink for all its clients. A repeat is harmless to a viewer.
                for topic in Topic::ALL.into_iter().filter(|t| View::of(*t).contains(&view)) {
                    let job = latest.lock().unwrap_or_else(PoisonError::into_inner)[topic.index()].clone();
                    show(&job, &|v| v == view)?;
                }
            }
            Work::End => break,
        }
    }
    Ok(())
}

fn run(args: &Args) -> anyhow::Result<()> {
    let (host, port) = host_port(&args.bind)?;
    let process = Process::from_env()?;
    // Pipeline order, as the recorder drains: a client sees an episode's views in publishing
    // order.
    const ORDER: [Topic; 10] = [
        Topic::TaskPrompt,
        Topic::SceneTruth,
        Topic::RgbdFrame,
        Topic::SceneTask,
        Topic::GraspSet,
        Topic::PoseBatch,
        Topic::MotionPlan,
        Topic::Execution,
        Topic::Observation,
        Topic::Outcome,
    ];
    let subscribers = ORDER
        .into_iter()
        .map(|t| Ok(RawSubscriber::new(&process.node, t, graph::sizes(t))?))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let _attached = subscribers.iter().map(|s| process.waiter.attach(s)).collect::<Result<Vec<_>, _>>()?;

    // A context of our own: only these channels are served, whatever else logs to the default.
    let context = Context::new();
    let channels = channels(&context)?;
    let counts = Arc::new(Counts::default());
    let latest: Latest = Arc::new(Mutex::new(vec![Job::default(); Topic::ALL.len()]));
    let (to_converter, work) = sync_channel::<Work>(QUEUE);
    let on_subscribe = OnSubscribe { to_converter: to_converter.clone(), counts: counts.clone() };
    let server = WebSocketServer::new()
        .name("reorient")
        .context(&context)
        .bind(host, port)
        .message_backlog_size(args.backlog)
        .listener(Arc::new(on_subscribe))
        .start_blocking()
        .with_context(|| format!("starting the Foxglove WebSocket server on {}", args.bind))?;
    eprintln!("live: Foxglove WebSocket on ws://{host}:{}", server.port());

    let converter: JoinHandle<anyhow::Result<()>> = {
        let (channels, latest, counts) = (channels.clone(), latest.clone(), counts.clone());
        std::thread::Builder::new()
            .name("live-views".into())
            .spawn(move || convert(work, channels, latest, counts))
            .context("starting the converter thread")?
    };
    process.ready()?;

    let mut converter_gone = false;
    'run: loop {
        let wake = process.wait(Duration::from_secs(1))?;
        let d = Drain { channels: &channels, to_converter: &to_converter, latest: &latest, counts: &counts };
        loop {
            let mut n = 0;
            for sub in &subscribers {
                match d.drain(sub)? {
                    Ok(k) => n += k,
                    Err(Disconnected) => {
                        converter_gone = true;
                        break 'run;
                    }
                }
            }
            if n == 0 {
                break;
            }
        }
        if wake == Wake::Terminate {
            break;
        }
    }
    // Blocks while the queue is full: the converter finishes what it holds, then ends. An error
    // means it has ended already, with its own error for the join.
    let _ = to_converter.send(Work::End);
    let converted = converter.join().map_err(|_| anyhow::anyhow!("the converter thread panicked"))?;
    converted?;
    if converter_gone {
        anyhow::bail!("the converter thread ended early");
    }
    server.stop().wait_blocking();
    let load = |c: &AtomicU64| c.load(Ordering::Relaxed);
    eprintln!(
        "live: saw {} messages, {} of them watched; sent {} views; \
         {} watched messages not shown (the converter was busy)",
        load(&counts.seen),
        load(&counts.watched),
        load(&counts.sent),
        load(&counts.skipped),
    );
    Ok(())
}
