//! A host's share of a graph that spans several hosts: the topics that cross between this
//! host's iceoryx2 domain and the others', carried over Zenoh byte for byte, and the lifecycle
//! signals the launchers and camera-replay wait for.
//!
//! - **Messages**: each topic this host publishes and another subscribes ([`BridgeSpec::send`])
//!   is read from the local domain and put on Zenoh key `reorient/<run>/topic/<topic>`; each
//!   topic another host publishes and this one subscribes ([`BridgeSpec::receive`]) is taken
//!   from there and published into the local domain. The payload is the message's `#[repr(C)]`
//!   bytes, unchanged: header, sequence number and timestamps arrive as they were sent, so the
//!   recorder's sequence check and a replay see no difference. An arriving message of another
//!   size or schema version is an error naming the topic, never published.
//! - **No loss**: Zenoh publishers block when the link is congested
//!   ([`CongestionControl::Block`], reliable TCP), and arriving messages wait in a bounded
//!   queue for the local publisher, which waits for full subscriber buffers like every
//!   publisher of the graph (`bus`): a slow reader slows the sender, nothing is dropped.
//! - **Lifecycle**: the signals of this host's processes ([`BridgeSpec::relay`], their
//!   lifecycle indices) go out on `reorient/<run>/lifecycle/<host>`; the other hosts' come in
//!   and are notified locally, so `after` and camera-replay's world-ready wait work across
//!   hosts.
//! - **Presence**: each bridge holds a Zenoh liveliness token `reorient/<run>/host/<host>`,
//!   declared after its subscribers, so a bridge that sees every peer's token knows they can
//!   receive: [`Bridge::connect`] returns then. A peer's token vanishing means its bridge
//!   stopped: [`Bridge::run`] ends there (ordinarily on the hosts without the run's ending
//!   process, when the ending host shut down).
//!
//! - **Who**: over `quic/` and `tls/` endpoints, only hosts with a certificate of the deployment's CA get
//!   in, and each may publish only its own topics ([`security`]); plain `tcp/` is for loopback.
//! - **Bad bytes**: an arriving message that fails the checks (size, schema version, topic) is
//!   dropped, counted and reported with the host it came from; it never ends the run. A host
//!   that sends [`MAX_REFUSED`] of them is stopped: its messages are no longer taken, and the
//!   rest of the graph goes on.
//!
//! Zenoh runs as a peer with explicit endpoints: multicast and gossip scouting are off, so a
//! bridge talks to exactly the endpoints of the launch file.
//!
//! Main types: [`BridgeSpec`] (what one host's bridge forwards), [`Bridge`] (open, connect, run)
//! and [`Traffic`] (what it forwarded).

pub mod certs;
pub mod outside;
pub mod security;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::{
    Domain, LifecycleEvent, LifecycleListener, LifecycleRelay, RawPublishError, RawPublisher, RawSubscriber,
    Signal, Sizes, Waiter, Wake,
};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use msgs::Topic;
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use security::keys;
pub use security::{Grant, Security, TlsFiles};

/// Why a bridge stopped.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error("zenoh: {what}: {message}")]
    Zenoh { what: String, message: String },
    #[error("host {host} left the run while this host's part of it was still running")]
    PeerLeft { host: String },
    #[error(
        "hosts {missing} did not join within {seconds} s (are their launchers started, and the endpoints right?)"
    )]
    NotConnected { missing: String, seconds: u64 },
    #[error("the bridge's sending thread {0}")]
    Sender(String),
}

fn zenoh_err(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> BridgeError {
    let what = what.into();
    move |e| BridgeError::Zenoh { what, message: e.to_string() }
}

/// What one host's bridge forwards; the launcher derives it from the launch file.
#[derive(Clone, Debug)]
pub struct BridgeSpec {
    /// The run's name, shared by every host's launcher: the Zenoh keys' prefix.
    pub run: String,
    /// This host.
    pub host: String,
    /// This host's iceoryx2 domain.
    pub domain: String,
    /// Zenoh endpoints to listen on and to connect to (`quic/ADDRESS:PORT` or `tls/...`, or
    /// `tcp/` on loopback). QUIC and TLS over TCP take the same certificate settings.
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// How the links are secured: this host's certificate, or none on loopback.
    pub security: Security,
    /// Topics published here and read on another host.
    pub send: Vec<Topic>,
    /// Topics read here and published on another host.
    pub receive: Vec<Topic>,
    /// Lifecycle indices of this host's processes, whose signals the other hosts get.
    pub relay: Vec<usize>,
    /// The other hosts, with what each sends and receives (what the access control grants).
    pub peers: Vec<Grant>,
    /// Service sizes of each topic (the graph's, so that the bridge's ports fit its services).
    pub sizes: fn(Topic) -> Sizes,
}

impl BridgeSpec {
    fn topic_key(&self, topic: Topic) -> String {
        keys::topic(&self.run, topic)
    }

    fn lifecycle_key(&self, host: &str) -> String {
        keys::lifecycle(&self.run, host)
    }

    fn host_key(&self, host: &str) -> String {
        keys::host(&self.run, host)
    }

    fn peer_names(&self) -> impl Iterator<Item = &str> {
        self.peers.iter().map(|p| p.host.as_str())
    }

    /// The host that publishes `topic`, by the launch file.
    fn owner_of(&self, topic: Topic) -> &str {
        self.peers.iter().find(|p| p.sends.contains(&topic)).map_or("(none)", |p| p.host.as_str())
    }

    /// Who a message on a key of `owner` came from, as far as the links can tell: over TLS the
    /// access control lets only `owner`'s certificate put there; plain TCP proves nothing.
    fn sender(&self, owner: &str) -> String {
        match self.security {
            Security::Tls(_) => format!("host {owner} (by its certificate)"),
            Security::LoopbackTcp => {
                format!("a peer on the unauthenticated tcp/ link (the launch file gives it to host {owner})")
            }
        }
    }

    /// The Zenoh session's configuration: a peer with this host's endpoints, no scouting; over
    /// TLS, mutual authentication and access control by certificate name.
    fn zenoh_config(&self) -> Result<zenoh::Config, BridgeError> {
        let mut config = zenoh::Config::default();
        let list =
            |v: &[String]| format!("[{}]", v.iter().map(|e| format!("{e:?}")).collect::<Vec<_>>().join(","));
        let mut entries = vec![
            ("id", format!("{:?}", security::zenoh_id(&self.host))),
            ("mode", "\"peer\"".to_string()),
            ("listen/endpoints", list(&self.listen)),
            ("connect/endpoints", list(&self.connect)),
            ("scouting/multicast/enabled", "false".into()),
            ("scouting/gossip/enabled", "false".into()),
            // A host started before the one it connects to keeps trying, briefly spaced.
            ("connect/retry", "{ period_init_ms: 100, period_max_ms: 1000 }".into()),
        ];
        if let Security::Tls(files) = &self.security {
            let path = |p: &std::path::Path| format!("{:?}", p.display().to_string());
            entries.extend([
                ("transport/link/tls/root_ca_certificate", path(&files.ca)),
                ("transport/link/tls/listen_certificate", path(&files.certificate)),
                ("transport/link/tls/listen_private_key", path(&files.key)),
                ("transport/link/tls/connect_certificate", path(&files.certificate)),
                ("transport/link/tls/connect_private_key", path(&files.key)),
                ("transport/link/tls/enable_mtls", "true".into()),
                // A peer is known by its certificate's name, which the access control checks,
                // not by the address it is reached at.
                ("transport/link/tls/verify_name_on_connect", "false".into()),
                ("access_control", security::access_control(&self.run, &self.host, &self.peers).to_string()),
            ]);
        }
        for (key, value) in entries {
            config.insert_json5(key, &value).map_err(|e| BridgeError::Zenoh {
                what: format!("config {key} = {value}"),
                message: e.to_string(),
            })?;
        }
        Ok(config)
    }
}

/// Messages and bytes forwarded per topic, in [`Topic::ALL`] order, and what was refused.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    pub sent: [(u64, u64); Topic::ALL.len()],
    pub received: [(u64, u64); Topic::ALL.len()],
    pub signals_sent: u64,
    pub signals_received: u64,
    /// Arrived messages and signals dropped for failing the checks, by the host whose keys
    /// they came on (over TLS, only that host's certificate may put there).
    pub refused: BTreeMap<String, u64>,
    /// Hosts whose messages were no longer taken, having sent [`MAX_REFUSED`] bad ones.
    pub stopped: Vec<String>,
    /// Messages Zenoh's access control refused on this process's links, by the link's host (or
    /// Zenoh id), kind and key; `None` without access control (plain TCP) or when
    /// [`security::count_refusals`] could not install its counter.
    pub access_refused: Option<BTreeMap<(String, String, String), u64>>,
}

impl std::fmt::Display for Traffic {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let list = |counts: &[(u64, u64)]| {
            let items: Vec<String> = Topic::ALL
                .iter()
                .zip(counts)
                .filter(|(_, (n, _))| *n > 0)
                .map(|(t, (n, bytes))| format!("{} {n} ({})", t.name(), size(*bytes)))
                .collect();
            if items.is_empty() { "nothing".to_string() } else { items.join(", ") }
        };
        write!(
            f,
            "sent {}; received {}; lifecycle signals {} sent, {} received",
            list(&self.sent),
            list(&self.received),
            self.signals_sent,
            self.signals_received
        )?;
        let refused: u64 = self.refused.values().sum();
        let by_host = |m: &BTreeMap<String, u64>| {
            m.iter().map(|(h, n)| format!("{n} on host {h}'s keys")).collect::<Vec<_>>().join(", ")
        };
        write!(f, "; refused {refused} failing the checks")?;
        if refused > 0 {
            write!(f, " ({})", by_host(&self.refused))?;
        }
        if !self.stopped.is_empty() {
            write!(f, "; stopped taking messages from {}", self.stopped.join(", "))?;
        }
        if let Some(access_refused) = &self.access_refused {
            let access: u64 = access_refused.values().sum();
            write!(f, "; refused {access} by access control")?;
            if access > 0 {
                let items: Vec<String> = access_refused
                    .iter()
                    .map(|((who, kind, key), n)| format!("{n} {kind} on {key} from {who}"))
                    .collect();
                write!(f, " ({})", items.join(", "))?;
            }
        }
        Ok(())
    }
}

/// Bad messages a host may send before the bridge stops taking its messages: a well-behaved
/// host sends none (its bridge forwards what its own processes published), so a few means a
/// broken or hostile peer, not noise.
pub const MAX_REFUSED: u64 = 10;

fn size(bytes: u64) -> String {
    match bytes {
        b if b >= 1_000_000 => format!("{:.1} MB", b as f64 / 1e6),
        b if b >= 1_000 => format!("{:.1} kB", b as f64 / 1e3),
        b => format!("{b} B"),
    }
}

/// What the Zenoh callbacks and the sending thread hand the bridge's main loop.
enum Inbound {
    Message(Topic, ZBytes),
    /// A lifecycle signal, from the host whose key it arrived on.
    Signal(String, ZBytes),
    Peer {
        host: String,
        present: bool,
    },
    /// The sending thread's subscribers exist: what this host publishes from now on crosses.
    SenderReady,
    /// The sending thread ended: SIGTERM arrived (Ok) or it failed.
    SenderDone(Result<SentCounts, BridgeError>),
}

type SentCounts = [(u64, u64); Topic::ALL.len()];

/// The threads that read this host's domain: messages, and lifecycle signals.
const SENDING_THREADS: usize = 2;

/// Arriving messages waiting for the local publisher: a few frames. When full, Zenoh's
/// receiving task waits, and through TCP the sender: back-pressure, not loss.
const INBOUND_QUEUE: usize = 8;

/// A host's bridge: its Zenoh session and the local ports. Not `Send`: iceoryx2 ports stay on
/// the thread that made them.
pub struct Bridge {
    spec: BridgeSpec,
    zenoh_session: zenoh::Session,
    inbound: Receiver<Inbound>,
    inlets: Vec<RawPublisher>,
    signals: LifecycleRelay,
    _node: bus::IpcNode,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// The subscribers of each peer's keys, by peer: dropped when it is stopped.
    peer_subscribers: BTreeMap<String, Vec<zenoh::pubsub::Subscriber<()>>>,
    _token: zenoh::liveliness::LivelinessToken,
    publishers: Arc<Vec<(Topic, zenoh::pubsub::Publisher<'static>)>>,
    senders: Vec<JoinHandle<()>>,
    stop_sender: Arc<AtomicBool>,
    signals_sent: Arc<AtomicU64>,
    peers_present: BTreeSet<String>,
    senders_ready: usize,
    traffic: Traffic,
}

impl Bridge {
    /// Opens the Zenoh session and the local ports, declares the subscribers, then the
    /// liveliness token, and starts the sending thread. Returns at once: [`Bridge::connect`]
    /// waits for the peers.
    pub fn open(spec: BridgeSpec) -> Result<Bridge, BridgeError> {
        let domain = Domain::new(&spec.domain)?;
        let node = domain.node(&format!("bridge-{}", spec.host))?;
        let mut inlets = Vec::new();
        for &topic in &spec.receive {
            inlets.push(RawPublisher::new(&node, topic, (spec.sizes)(topic))?);
        }
        let signals = LifecycleRelay::new(&domain, &node)?;
        let zenoh_session =
            zenoh::open(spec.zenoh_config()?).wait().map_err(zenoh_err("opening the Zenoh session"))?;
        let (tx, inbound) = crossbeam_channel::bounded(INBOUND_QUEUE);
        let mut subscribers = Vec::new();
        let mut peer_subscribers: BTreeMap<String, Vec<_>> = BTreeMap::new();
        for &topic in &spec.receive {
            let tx = tx.clone();
            let sub = zenoh_session
                .declare_subscriber(spec.topic_key(topic))
                .callback(move |s| {
                    // Blocks while the queue is full (back-pressure); fails only once the
                    // bridge is gone, when nothing is left to deliver to.
                    let _ = tx.send(Inbound::Message(topic, s.payload().clone()));
                })
                .wait()
                .map_err(zenoh_err(format!("subscribing to {}", spec.topic_key(topic))))?;
            peer_subscribers.entry(spec.owner_of(topic).to_string()).or_default().push(sub);
        }
        for peer in spec.peer_names() {
            let (tx, from) = (tx.clone(), peer.to_string());
            let sub = zenoh_session
                .declare_subscriber(spec.lifecycle_key(peer))
                .callback(move |s| {
                    let _ = tx.send(Inbound::Signal(from.clone(), s.payload().clone()));
                })
                .wait()
                .map_err(zenoh_err(format!("subscribing to {}", spec.lifecycle_key(peer))))?;
            peer_subscribers.entry(peer.to_string()).or_default().push(sub);
        }
        let host_prefix = spec.host_key("");
        let presence_tx = tx.clone();
        let presence = zenoh_session
            .liveliness()
            .declare_subscriber(spec.host_key("*"))
            .history(true)
            .callback(move |s| {
                let host = s.key_expr().as_str().trim_start_matches(&host_prefix).to_string();
                let present = s.kind() == SampleKind::Put;
                let _ = presence_tx.send(Inbound::Peer { host, present });
            })
            .wait()
            .map_err(zenoh_err("watching the other hosts' presence"))?;
        subscribers.push(presence);
        let mut publishers = Vec::new();
        for &topic in &spec.send {
            let publisher = zenoh_session
                .declare_publisher(spec.topic_key(topic))
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zenoh_err(format!("publishing {}", spec.topic_key(topic))))?;
            publishers.push((topic, publisher));
        }
        let signal_publisher = zenoh_session
            .declare_publisher(spec.lifecycle_key(&spec.host))
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zenoh_err(format!("publishing {}", spec.lifecycle_key(&spec.host))))?;
        // Declared last: a peer that sees it finds every subscriber above in place.
        let token = zenoh_session
            .liveliness()
            .declare_token(spec.host_key(&spec.host))
            .wait()
            .map_err(zenoh_err("declaring this host's presence"))?;
        let publishers = Arc::new(publishers);
        let stop_sender = Arc::new(AtomicBool::new(false));
        let signals_sent = Arc::new(AtomicU64::new(0));
        let messages = {
            let (spec, publishers, stop, tx) =
                (spec.clone(), Arc::clone(&publishers), Arc::clone(&stop_sender), tx.clone());
            std::thread::Builder::new()
                .name("bridge-send".into())
                .spawn(move || {
                    let result = send_loop(&spec, &publishers, &stop, &tx);
                    let _ = tx.send(Inbound::SenderDone(result));
                })
                .map_err(|e| BridgeError::Sender(format!("could not start: {e}")))?
        };
        let signals_thread = {
            let (spec, stop, count) = (spec.clone(), Arc::clone(&stop_sender), Arc::clone(&signals_sent));
            std::thread::Builder::new()
                .name("bridge-signals".into())
                .spawn(move || {
                    if let Err(e) = signal_loop(&spec, &signal_publisher, &stop, &count, &tx) {
                        let _ = tx.send(Inbound::SenderDone(Err(e)));
                    }
                })
                .map_err(|e| BridgeError::Sender(format!("could not start: {e}")))?
        };
        Ok(Bridge {
            spec,
            zenoh_session,
            inbound,
            inlets,
            signals,
            _node: node,
            _subscribers: subscribers,
            peer_subscribers,
            _token: token,
            publishers,
            senders: vec![messages, signals_thread],
            stop_sender,
            signals_sent,
            peers_present: BTreeSet::new(),
            senders_ready: 0,
            traffic: Traffic::default(),
        })
    }

    /// Waits until every peer's bridge is present, every sent topic has a subscriber there and
    /// this host's subscribers of them exist; forwards whatever arrives meanwhile. `Ok(false)`:
    /// SIGTERM came first.
    pub fn connect(&mut self, timeout: Duration) -> Result<bool, BridgeError> {
        let deadline = Instant::now() + timeout;
        loop {
            let peers_in = self.spec.peer_names().all(|p| self.peers_present.contains(p));
            if peers_in && self.senders_ready == SENDING_THREADS && self.sends_matched()? {
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                let missing: Vec<&str> =
                    self.spec.peer_names().filter(|p| !self.peers_present.contains(*p)).collect();
                let missing = if missing.is_empty() {
                    "(the subscribers of this host's topics)".to_string()
                } else {
                    missing.join(", ")
                };
                return Err(BridgeError::NotConnected { missing, seconds: timeout.as_secs() });
            }
            // A peer leaving before all have joined may come back: keep waiting.
            if self.step((deadline - now).min(Duration::from_millis(20)))? == Some(Ended::Terminated) {
                return Ok(false);
            }
        }
    }

    /// Set it to end [`Bridge::run`] as SIGTERM would (for a bridge run inside a test or a
    /// benchmark rather than as its own process).
    pub fn stop_handle(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop_sender)
    }

    fn sends_matched(&self) -> Result<bool, BridgeError> {
        for (topic, p) in self.publishers.iter() {
            let status =
                p.matching_status().wait().map_err(zenoh_err(format!("matching of {}", topic.name())))?;
            if !status.matching() {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Forwards until SIGTERM, or, with `end_with_peers`, until every peer's bridge has left:
    /// then delivers what already arrived and returns the traffic. A peer leaving without
    /// `end_with_peers` is [`BridgeError::PeerLeft`].
    pub fn run(mut self, end_with_peers: bool) -> Result<Traffic, BridgeError> {
        loop {
            match self.step(Duration::from_millis(200))? {
                None => {}
                Some(Ended::Terminated) => return self.finish(),
                Some(Ended::PeerLeft(_)) if end_with_peers && self.peers_present.is_empty() => {
                    return self.finish();
                }
                Some(Ended::PeerLeft(_)) if end_with_peers => {}
                Some(Ended::PeerLeft(host)) => {
                    let _ = self.finish();
                    return Err(BridgeError::PeerLeft { host });
                }
            }
        }
    }

    /// Handles one item of the queue, if any arrives within `wait`.
    fn step(&mut self, wait: Duration) -> Result<Option<Ended>, BridgeError> {
        let item = match self.inbound.recv_timeout(wait) {
            Ok(item) => item,
            Err(RecvTimeoutError::Timeout) => return Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                return Err(BridgeError::Sender("ended without a word".into()));
            }
        };
        match item {
            Inbound::Message(topic, payload) => self.deliver(topic, &payload)?,
            Inbound::Signal(from, payload) => self.deliver_signal(&from, &payload)?,
            Inbound::Peer { host, present } if self.spec.peer_names().any(|p| p == host) => {
                if present {
                    self.peers_present.insert(host);
                } else if self.peers_present.remove(&host) {
                    return Ok(Some(Ended::PeerLeft(host)));
                }
            }
            // This host's own token, or a host the launch file does not know.
            Inbound::Peer { .. } => {}
            Inbound::SenderReady => self.senders_ready += 1,
            Inbound::SenderDone(result) => {
                self.traffic.sent = result?;
                return Ok(Some(Ended::Terminated));
            }
        }
        Ok(None)
    }

    /// Publishes an arrived message locally, once its bytes are a whole message of `topic`;
    /// one that is not is refused.
    fn deliver(&mut self, topic: Topic, payload: &ZBytes) -> Result<(), BridgeError> {
        let owner = self.spec.owner_of(topic);
        if self.traffic.stopped.iter().any(|h| h == owner) {
            return Ok(());
        }
        let bytes = payload.to_bytes();
        let Some(inlet) = self.inlets.iter().find(|p| p.topic() == topic) else { return Ok(()) };
        match inlet.publish(&bytes) {
            Ok(_) => {}
            Err(RawPublishError::Invalid(why)) => {
                let owner = owner.to_string();
                self.refuse(&owner, &why.to_string());
                return Ok(());
            }
            Err(RawPublishError::Bus(b)) => return Err(BridgeError::Bus(b)),
        }
        let slot = &mut self.traffic.received[topic.index()];
        slot.0 += 1;
        slot.1 += bytes.len() as u64;
        Ok(())
    }

    /// Relays a lifecycle signal that arrived on host `from`'s key; bytes that are not one are
    /// refused.
    fn deliver_signal(&mut self, from: &str, payload: &ZBytes) -> Result<(), BridgeError> {
        if self.traffic.stopped.iter().any(|h| h == from) {
            return Ok(());
        }
        match decode_signal(&payload.to_bytes()) {
            Some(event) => {
                self.signals.relay(event)?;
                self.traffic.signals_received += 1;
            }
            None => self.refuse(from, &format!("lifecycle signal: {} bytes, not a signal", payload.len())),
        }
        Ok(())
    }

    /// Drops a message of host `owner`'s keys that failed the checks: counted, reported, and
    /// at [`MAX_REFUSED`] the host's messages are no longer taken.
    fn refuse(&mut self, owner: &str, why: &str) {
        let count = self.traffic.refused.entry(owner.to_string()).or_default();
        *count += 1;
        let n = *count;
        let (host, sender) = (&self.spec.host, self.spec.sender(owner));
        eprintln!("bridge {host}: dropped a message from {sender}: {why}");
        if n >= MAX_REFUSED {
            // Dropping the subscribers undeclares them: the peer's messages stop coming here.
            self.peer_subscribers.remove(owner);
            self.traffic.stopped.push(owner.to_string());
            eprintln!(
                "bridge {host}: {n} messages from {sender} failed the checks: no longer taking messages \
                 on host {owner}'s keys; the rest of the graph goes on"
            );
        }
    }

    /// Stops the sending thread (if it still runs), delivers what already arrived, closes the
    /// Zenoh session.
    fn finish(mut self) -> Result<Traffic, BridgeError> {
        self.stop_sender.store(true, Ordering::Relaxed);
        for sender in self.senders.drain(..) {
            let _ = sender.join();
        }
        self.traffic.signals_sent = self.signals_sent.load(Ordering::Relaxed);
        while let Ok(item) = self.inbound.try_recv() {
            match item {
                Inbound::Message(topic, payload) => self.deliver(topic, &payload)?,
                Inbound::SenderDone(result) => self.traffic.sent = result?,
                Inbound::Signal(..) | Inbound::Peer { .. } | Inbound::SenderReady => {}
            }
        }
        let mut traffic = self.traffic.clone();
        if matches!(self.spec.security, Security::Tls(_)) && security::counting() {
            let run_keys = keys::run(&self.spec.run);
            let mut refused = BTreeMap::new();
            for ((zid, kind, key), n) in security::refusals() {
                if key.starts_with(&run_keys) {
                    let who = security::host_of_zid(&zid, self.spec.peer_names())
                        .map_or(format!("peer {zid}"), |h| format!("host {h}"));
                    *refused.entry((who, kind, key)).or_default() += n;
                }
            }
            traffic.access_refused = Some(refused);
        }
        self.zenoh_session.close().wait().map_err(zenoh_err("closing the Zenoh session"))?;
        Ok(traffic)
    }
}

impl Drop for Bridge {
    /// A bridge given up on an error still stops its sending thread.
    fn drop(&mut self) {
        self.stop_sender.store(true, Ordering::Relaxed);
        for sender in self.senders.drain(..) {
            let _ = sender.join();
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
enum Ended {
    Terminated,
    PeerLeft(String),
}

/// The sending thread: local subscribers of the sent topics, woken by iceoryx2, forwarding to
/// Zenoh until SIGTERM (or `stop`); a last drain after it.
fn send_loop(
    spec: &BridgeSpec,
    publishers: &[(Topic, zenoh::pubsub::Publisher<'static>)],
    stop: &AtomicBool,
    ready: &Sender<Inbound>,
) -> Result<SentCounts, BridgeError> {
    let domain = Domain::new(&spec.domain)?;
    let node = domain.node(&format!("bridge-{}-send", spec.host))?;
    let waiter = Waiter::new(&domain)?;
    let mut outlets = Vec::new();
    for (topic, publisher) in publishers {
        outlets.push((RawSubscriber::new(&node, *topic, (spec.sizes)(*topic))?, publisher));
    }
    let mut attached = Vec::new();
    for (o, _) in &outlets {
        attached.push(waiter.attach(o)?);
    }
    let _ = ready.send(Inbound::SenderReady);
    let mut sent = [(0u64, 0u64); Topic::ALL.len()];
    if outlets.is_empty() {
        // Nothing to send: only SIGTERM to watch for (a wait set needs something attached).
        while !stop.load(Ordering::Relaxed) {
            if bus::termination_requested() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        return Ok(sent);
    }
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        loop {
            let mut n = 0;
            for (o, publisher) in &outlets {
                while let Some(sample) = o.receive()? {
                    let bytes = sample.bytes();
                    publisher
                        .put(bytes.to_vec())
                        .wait()
                        .map_err(zenoh_err(format!("sending {}", o.topic().name())))?;
                    let slot = &mut sent[o.topic().index()];
                    slot.0 += 1;
                    slot.1 += bytes.len() as u64;
                    n += 1;
                }
            }
            if n == 0 {
                break;
            }
        }
        if wake == Wake::Terminate || stop.load(Ordering::Relaxed) {
            return Ok(sent);
        }
    }
}

/// The signals thread: this host's processes' lifecycle signals out to the other hosts, until
/// `stop`. A thread of its own because a [`Waiter`] consumes the signals it wakes for.
fn signal_loop(
    spec: &BridgeSpec,
    publisher: &zenoh::pubsub::Publisher<'static>,
    stop: &AtomicBool,
    count: &AtomicU64,
    ready: &Sender<Inbound>,
) -> Result<(), BridgeError> {
    let domain = Domain::new(&spec.domain)?;
    let node = domain.node(&format!("bridge-{}-signals", spec.host))?;
    let signals = LifecycleListener::new(&domain, &node)?;
    let _ = ready.send(Inbound::SenderReady);
    let relay: BTreeSet<usize> = spec.relay.iter().copied().collect();
    while !stop.load(Ordering::Relaxed) {
        for event in signals.wait(Duration::from_millis(100))? {
            // Only this host's processes (the signals relayed in from other hosts would echo),
            // and no heartbeats: only the local launcher watches those.
            if relay.contains(&event.index) && event.signal != Signal::Heartbeat {
                publisher
                    .put(encode_signal(event).to_vec())
                    .wait()
                    .map_err(zenoh_err("sending a lifecycle signal"))?;
                count.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
    Ok(())
}

/// A lifecycle signal on the wire: the process index, little-endian u32, and the signal.
fn encode_signal(event: LifecycleEvent) -> [u8; 5] {
    let i = (event.index as u32).to_le_bytes();
    [i[0], i[1], i[2], i[3], event.signal as u8]
}

fn decode_signal(bytes: &[u8]) -> Option<LifecycleEvent> {
    let [a, b, c, d, s] = *bytes else { return None };
    let index = u32::from_le_bytes([a, b, c, d]) as usize;
    let signal = match s {
        0 => Signal::Ready,
        1 => Signal::Heartbeat,
        2 => Signal::Restarted,
        3 => Signal::WorldReady,
        _ => return None,
    };
    (index < bus::MAX_PROCESSES).then_some(LifecycleEvent { index, signal })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_round_trip_and_bad_ones_are_refused() {
        for signal in [Signal::Ready, Signal::Heartbeat, Signal::Restarted, Signal::WorldReady] {
            let e = LifecycleEvent { index: 7, signal };
            assert_eq!(decode_signal(&encode_signal(e)), Some(e));
        }
        assert_eq!(decode_signal(&[1, 0, 0, 0]), None, "too short");
        assert_eq!(decode_signal(&[1, 0, 0, 0, 9]), None, "no such signal");
        assert_eq!(decode_signal(&[200, 0, 0, 0, 0]), None, "index beyond the launch file's");
    }
}
