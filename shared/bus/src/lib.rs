//! The graph's transport over iceoryx2: one isolated domain per run, topics with explicitly
//! sized services, and publishing in place into loaned shared memory.
//!
//! - [`Domain`]: an iceoryx2 config whose file prefix is unique to the run, so parallel runs
//!   and tests never see each other's services.
//! - [`Sizes`]: publishers, subscribers, nodes, subscriber buffer and history, all explicit
//!   (iceoryx2's defaults, 2 publishers and a buffer of 2, are too small for a graph).
//! - [`publish_in_place`]: loans a sample, zeroes it where it lies, lets the caller fill it
//!   through `&mut T`, sends it. A 537 KB frame is never built on the stack or copied.
//! - Back-pressure instead of loss: a subscriber's full buffer is never overwritten (safe
//!   overflow off); the publisher waits for it, up to [`BACKPRESSURE_LIMIT`], and
//!   [`Publisher`] reports every wait and every sample a stuck subscriber did not get.
//! - [`Publisher`] / [`Subscriber`] / [`Waiter`]: the same ports paired with an event service
//!   per topic (`reorient/<topic>/ready`), so a process sleeps in [`Waiter::wait`] until data
//!   may be there instead of spinning (six processes share two cores). [`RawSubscriber`] /
//!   [`RawPublisher`]: the same for a topic chosen at run time, as message bytes.
//! - [`Lifecycle`] / [`LifecycleListener`]: ready, heartbeat and restarted signals between the
//!   processes and the launcher over one event service, `reorient/lifecycle`;
//!   [`LifecycleRelay`] notifies another host's signals there.
//! - [`Domain::cleanup_dead_nodes`] / [`Domain::leftovers`]: removal of what a crashed process
//!   left behind, and a read-only check that a finished run left nothing.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt::Debug;
use std::path::{Path as StdPath, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use iceoryx2::node::NodeCleanupFailure;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use iceoryx2_bb_posix::signal::SignalHandler;
use msgs::{Topic, Zeroable};

/// A node of a domain (what [`Domain::node`] returns).
pub type IpcNode = Node<ipc::Service>;

/// Transport errors, each naming the topic or domain.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("domain {domain:?}: {message}")]
    Domain { domain: String, message: String },
    #[error("{topic}: {message}")]
    Topic { topic: &'static str, message: String },
    #[error("environment variable {variable}: {message}")]
    Env { variable: &'static str, message: String },
}

/// Service sizes of one topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    pub publishers: usize,
    pub subscribers: usize,
    pub nodes: usize,
    /// Samples a subscriber may hold unread; a publisher that finds it full waits (never
    /// overwrites), so a slow reader slows the graph instead of losing data.
    pub buffer: usize,
    /// Samples a late subscriber still gets.
    pub history: usize,
}

impl Default for Sizes {
    fn default() -> Self {
        Sizes { publishers: 2, subscribers: 8, nodes: 16, buffer: 4, history: 0 }
    }
}

/// An isolated iceoryx2 domain.
pub struct Domain {
    name: String,
    config: Config,
}

impl Domain {
    /// The domain of run `name` (letters, digits, `-`, `_`; at most 32 bytes).
    pub fn new(name: &str) -> Result<Self, BusError> {
        let err = |message: String| BusError::Domain { domain: name.to_string(), message };
        if name.is_empty()
            || name.len() > 32
            || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        {
            return Err(err("a domain name is 1-32 letters, digits, '-' or '_'".into()));
        }
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(format!("rx_{name}_").as_bytes()).map_err(|e| err(format!("{e:?}")))?;
        Ok(Domain { name: name.to_string(), config })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    fn err(&self, message: String) -> BusError {
        BusError::Domain { domain: self.name.clone(), message }
    }

    /// Removes the stale resources of every dead node of this domain; returns how many nodes were
    /// cleaned. iceoryx2 sees a node as dead only once its process is gone *and reaped*, so a
    /// launcher calls this after `wait` on the child, before restarting it.
    pub fn cleanup_dead_nodes(&self) -> Result<usize, BusError> {
        let mut cleaned = 0;
        let mut failures = Vec::new();
        Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                match view.try_remove_stale_resources() {
                    Ok(()) => cleaned += 1,
                    // Someone else (another launcher, a node's own cleanup) got there first.
                    Err(NodeCleanupFailure::ResourcesAlreadyCleanedUp)
                    | Err(NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode) => {}
                    Err(e) => failures.push(format!("{e:?}")),
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| self.err(format!("listing nodes: {e:?}")))?;
        if failures.is_empty() {
            Ok(cleaned)
        } else {
            Err(self.err(format!("removing stale resources of dead nodes: {}", failures.join(", "))))
        }
    }

    /// Files of this domain still present in `/dev/shm` and under iceoryx2's root directory
    /// (`/tmp/iceoryx2/` on Linux), found by the `rx_<name>_` prefix. Read-only: deleting these by
    /// hand corrupts the services of a live run, so this only reports. Not counted: the 16-byte
    /// `*.global_mgmt` segment, iceoryx2's node counter of the domain, which it keeps on purpose
    /// after every node is gone. (A domain `a` also sees the files of a domain `a_b`; name
    /// parallel runs so that neither prefixes the other.)
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let prefix = format!("rx_{}_", self.name);
        let root = String::from_utf8_lossy(self.config.global.root_path().as_bytes()).into_owned();
        let mut found = Vec::new();
        for dir in [StdPath::new("/dev/shm"), StdPath::new(&root)] {
            collect_prefixed(dir, &prefix, &mut found);
        }
        found.sort();
        found
    }

    /// A node of this domain.
    pub fn node(&self, name: &str) -> Result<Node<ipc::Service>, BusError> {
        let err = |message: String| BusError::Domain { domain: self.name.clone(), message };
        let node_name = NodeName::new(name).map_err(|e| err(format!("node name {name:?}: {e:?}")))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&self.config)
            .create::<ipc::Service>()
            .map_err(|e| err(format!("creating node {name:?}: {e:?}")))
    }
}

type Service<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

fn service<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    topic: Topic,
    sizes: Sizes,
) -> Result<Service<T>, BusError> {
    let t = topic.service_name();
    let err = |message: String| BusError::Topic { topic: t, message };
    let name: ServiceName = t.try_into().map_err(|e| err(format!("service name: {e:?}")))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(sizes.publishers)
        .max_subscribers(sizes.subscribers)
        .max_nodes(sizes.nodes)
        .subscriber_max_buffer_size(sizes.buffer)
        .history_size(sizes.history)
        // A full buffer makes the publisher wait; overwriting would lose a sample unseen.
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|e| err(format!("opening the service: {e:?}")))
}

/// How long a publisher waits for a subscriber whose buffer is full before it gives up on that
/// subscriber for the sample: far beyond any live reader's delay (a stage takes under a second),
/// so only a dead or stuck reader is skipped, and that is reported, never silent.
pub const BACKPRESSURE_LIMIT: Duration = Duration::from_secs(15);

/// What a publisher's back-pressure handler saw, for [`Publisher`] to report after a send.
#[derive(Debug, Default)]
pub struct Backpressure {
    /// The longest wait for a full subscriber buffer since the last report, microseconds.
    waited_us: AtomicU64,
    /// Deliveries given up after [`BACKPRESSURE_LIMIT`] since the last report.
    undelivered: AtomicU64,
}

impl Backpressure {
    /// Takes the figures since the last call: (longest wait, deliveries given up).
    pub fn take(&self) -> (Duration, u64) {
        let waited = Duration::from_micros(self.waited_us.swap(0, Ordering::Relaxed));
        (waited, self.undelivered.swap(0, Ordering::Relaxed))
    }

    /// The handler's decision for one retry: wait (sleeping once spinning is pointless, so the
    /// slow reader gets the core), or give up on this subscriber past the limit.
    fn on_full(&self, retries: u64, elapsed: Duration) -> BackpressureAction {
        self.waited_us.fetch_max(elapsed.as_micros() as u64, Ordering::Relaxed);
        if elapsed >= BACKPRESSURE_LIMIT {
            self.undelivered.fetch_add(1, Ordering::Relaxed);
            return BackpressureAction::DiscardData;
        }
        if retries > 64 {
            std::thread::sleep(Duration::from_micros(500));
        }
        BackpressureAction::Retry
    }
}

/// A publisher of `topic` (message type `T`) that waits for full subscriber buffers (see
/// [`Backpressure`]); `backpressure` collects what it waited.
pub fn publisher<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    topic: Topic,
    sizes: Sizes,
    backpressure: Arc<Backpressure>,
) -> Result<iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>, BusError> {
    service::<T>(node, topic, sizes)?
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(move |info: &BackpressureInfo| {
            backpressure.on_full(info.retries, info.elapsed_time)
        })
        .create()
        .map_err(|e| BusError::Topic { topic: topic.service_name(), message: format!("publisher: {e:?}") })
}

/// A subscriber of `topic` (message type `T`).
pub fn subscriber<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    topic: Topic,
    sizes: Sizes,
) -> Result<iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>, BusError> {
    service::<T>(node, topic, sizes)?
        .subscriber_builder()
        .create()
        .map_err(|e| BusError::Topic { topic: topic.service_name(), message: format!("subscriber: {e:?}") })
}

/// Loans a sample, zeroes it in shared memory, lets `fill` write it, and sends it; returns how
/// many subscribers received it.
pub fn publish_in_place<T: Debug + ZeroCopySend + Zeroable>(
    publisher: &iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    topic: Topic,
    fill: impl FnOnce(&mut T),
) -> Result<usize, BusError> {
    let err = |message: String| BusError::Topic { topic: topic.service_name(), message };
    let mut sample = publisher.loan_uninit().map_err(|e| err(format!("loan: {e:?}")))?;
    // SAFETY: `T: Zeroable` promises that all-zero bytes are a valid `T`, so after zeroing the
    // loaned memory in place it is initialised.
    let mut sample = unsafe {
        std::ptr::write_bytes(sample.payload_mut().as_mut_ptr(), 0, 1);
        sample.assume_init()
    };
    fill(sample.payload_mut());
    sample.send().map_err(|e| err(format!("send: {e:?}")))
}

/// Appends every file under `dir` (recursively) whose name starts with `prefix`. Unreadable or
/// missing directories contribute nothing: the check is best effort and must not fail a run.
fn collect_prefixed(dir: &StdPath, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            collect_prefixed(&path, prefix, found);
        } else if let name = entry.file_name().to_string_lossy()
            && name.starts_with(prefix)
            && !name.ends_with(".global_mgmt")
        {
            found.push(path);
        }
    }
}

type Listener = iceoryx2::port::listener::Listener<ipc::Service>;
type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// A received sample; derefs to the message in shared memory.
pub type Sample<T> = iceoryx2::sample::Sample<ipc::Service, T, ()>;

/// The wake-up event service of `topic`, sized like its publish-subscribe service.
fn topic_event(node: &Node<ipc::Service>, topic: Topic, sizes: Sizes) -> Result<EventService, BusError> {
    let t = topic.service_name();
    let err = |message: String| BusError::Topic { topic: t, message };
    let name: ServiceName =
        format!("{t}/ready").as_str().try_into().map_err(|e| err(format!("event service name: {e:?}")))?;
    node.service_builder(&name)
        .event()
        .max_notifiers(sizes.publishers)
        .max_listeners(sizes.subscribers)
        .max_nodes(sizes.nodes)
        .open_or_create()
        .map_err(|e| err(format!("opening the wake-up event service: {e:?}")))
}

/// A publisher that wakes the subscribers' [`Waiter`]s after each send. Samples not yet received
/// are gone once the publisher is dropped (its data segment goes with it): keep it alive until
/// the readers are done, e.g. until shutdown.
pub struct Publisher<T: Debug + ZeroCopySend + 'static> {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier,
    topic: Topic,
    backpressure: Arc<Backpressure>,
}

impl<T: Debug + ZeroCopySend + Zeroable + 'static> Publisher<T> {
    pub fn new(node: &Node<ipc::Service>, topic: Topic, sizes: Sizes) -> Result<Self, BusError> {
        let backpressure = Arc::new(Backpressure::default());
        let publisher = publisher::<T>(node, topic, sizes, Arc::clone(&backpressure))?;
        let notifier = topic_event(node, topic, sizes)?.notifier_builder().create().map_err(|e| {
            BusError::Topic { topic: topic.service_name(), message: format!("notifier: {e:?}") }
        })?;
        Ok(Publisher { publisher, notifier, topic, backpressure })
    }

    /// [`publish_in_place`], then a wake-up; returns how many subscribers received the sample.
    /// A wait of over 100 ms for a full subscriber buffer, and a subscriber given up on, are
    /// reported on stderr.
    pub fn publish_in_place(&self, fill: impl FnOnce(&mut T)) -> Result<usize, BusError> {
        let receivers = publish_in_place(&self.publisher, self.topic, fill)?;
        let (waited, undelivered) = self.backpressure.take();
        let topic = self.topic.service_name();
        if undelivered > 0 {
            eprintln!(
                "{topic}: {undelivered} subscriber(s) kept a full buffer for {} s and did not get this sample",
                BACKPRESSURE_LIMIT.as_secs()
            );
        } else if waited >= Duration::from_millis(100) {
            eprintln!("{topic}: waited {} ms for a subscriber's full buffer", waited.as_millis());
        }
        // Notify after the send: a woken subscriber must find the sample already there.
        self.notifier.notify().map_err(|e| BusError::Topic {
            topic: self.topic.service_name(),
            message: format!("notify: {e:?}"),
        })?;
        Ok(receivers)
    }
}

/// Something a [`Waiter`] can sleep on: a [`Subscriber`] or a [`LifecycleListener`].
pub trait Attachable {
    #[doc(hidden)]
    fn listener(&self) -> &Rc<Listener>;
}

/// A subscriber paired with the listener of its topic's wake-up events.
pub struct Subscriber<T: Debug + ZeroCopySend + 'static> {
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    // Shared with the `Waiter` it is attached to, which drains it after each wake-up.
    listener: Rc<Listener>,
    topic: Topic,
}

impl<T: Debug + ZeroCopySend + 'static> Subscriber<T> {
    pub fn new(node: &Node<ipc::Service>, topic: Topic, sizes: Sizes) -> Result<Self, BusError> {
        let subscriber = subscriber::<T>(node, topic, sizes)?;
        let listener = topic_event(node, topic, sizes)?.listener_builder().create().map_err(|e| {
            BusError::Topic { topic: topic.service_name(), message: format!("listener: {e:?}") }
        })?;
        Ok(Subscriber { subscriber, listener: Rc::new(listener), topic })
    }

    /// The next unread sample, if any. After a [`Wake::Data`], call until `None`.
    pub fn receive(&self) -> Result<Option<Sample<T>>, BusError> {
        self.subscriber.receive().map_err(|e| BusError::Topic {
            topic: self.topic.service_name(),
            message: format!("receive: {e:?}"),
        })
    }
}

impl<T: Debug + ZeroCopySend + 'static> Attachable for Subscriber<T> {
    fn listener(&self) -> &Rc<Listener> {
        &self.listener
    }
}

/// Calls `$make::<msgs::Type>` for the message type of `$topic` (each topic's type has the
/// topic's name): the one place a topic chosen at run time meets its type.
macro_rules! typed {
    ($topic:expr, $make:ident, $($arg:expr),*) => {
        match $topic {
            Topic::RgbdFrame => $make::<msgs::RgbdFrame>($($arg),*),
            Topic::TaskPrompt => $make::<msgs::TaskPrompt>($($arg),*),
            Topic::SceneTruth => $make::<msgs::SceneTruth>($($arg),*),
            Topic::SceneTask => $make::<msgs::SceneTask>($($arg),*),
            Topic::GraspSet => $make::<msgs::GraspSet>($($arg),*),
            Topic::PoseBatch => $make::<msgs::PoseBatch>($($arg),*),
            Topic::Outcome => $make::<msgs::Outcome>($($arg),*),
            Topic::MotionPlan => $make::<msgs::MotionPlan>($($arg),*),
            Topic::Execution => $make::<msgs::Execution>($($arg),*),
            Topic::Observation => $make::<msgs::Observation>($($arg),*),
        }
    };
}

/// A received sample of a [`RawSubscriber`]: the message's bytes where they lie in shared
/// memory, given back when dropped.
pub struct RawSample(Box<dyn SampleBytes>);

impl RawSample {
    pub fn bytes(&self) -> &[u8] {
        self.0.bytes()
    }
}

trait SampleBytes {
    fn bytes(&self) -> &[u8];
}

impl<T: Debug + ZeroCopySend + Zeroable + 'static> SampleBytes for Sample<T> {
    fn bytes(&self) -> &[u8] {
        msgs::bytes_of(&**self)
    }
}

trait RawReceive {
    fn receive(&self) -> Result<Option<RawSample>, BusError>;
    fn listener(&self) -> &Rc<Listener>;
}

impl<T: Debug + ZeroCopySend + Zeroable + 'static> RawReceive for Subscriber<T> {
    fn receive(&self) -> Result<Option<RawSample>, BusError> {
        Ok(Subscriber::receive(self)?.map(|s| RawSample(Box::new(s))))
    }

    fn listener(&self) -> &Rc<Listener> {
        &self.listener
    }
}

/// A [`Subscriber`] of a topic chosen at run time, giving each message as its bytes: for the
/// processes that pass messages on or show them without acting on them (a bridge, a viewer).
pub struct RawSubscriber {
    port: Box<dyn RawReceive>,
    topic: Topic,
}

impl RawSubscriber {
    pub fn new(node: &Node<ipc::Service>, topic: Topic, sizes: Sizes) -> Result<Self, BusError> {
        fn make<T: Debug + ZeroCopySend + Zeroable + 'static>(
            node: &Node<ipc::Service>,
            topic: Topic,
            sizes: Sizes,
        ) -> Result<Box<dyn RawReceive>, BusError> {
            Ok(Box::new(Subscriber::<T>::new(node, topic, sizes)?))
        }
        Ok(RawSubscriber { port: typed!(topic, make, node, topic, sizes)?, topic })
    }

    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// The next unread sample, if any (see [`Subscriber::receive`]).
    pub fn receive(&self) -> Result<Option<RawSample>, BusError> {
        self.port.receive()
    }
}

impl Attachable for RawSubscriber {
    fn listener(&self) -> &Rc<Listener> {
        self.port.listener()
    }
}

/// Why [`RawPublisher::publish`] did not publish.
#[derive(Debug, thiserror::Error)]
pub enum RawPublishError {
    /// The bytes are not a whole message of the topic in this build's schema.
    #[error(transparent)]
    Invalid(msgs::MsgError),
    #[error(transparent)]
    Bus(BusError),
}

trait RawSend {
    fn publish(&self, bytes: &[u8]) -> Result<usize, RawPublishError>;
}

impl<T: msgs::Message + Debug + ZeroCopySend + 'static> RawSend for Publisher<T> {
    fn publish(&self, bytes: &[u8]) -> Result<usize, RawPublishError> {
        msgs::check_bytes::<T>(bytes).map_err(RawPublishError::Invalid)?;
        self.publish_in_place(|m| msgs::copy_checked(m, bytes)).map_err(RawPublishError::Bus)
    }
}

/// A [`Publisher`] of a topic chosen at run time, publishing a message's bytes (a bridge's
/// side toward its own host).
pub struct RawPublisher {
    port: Box<dyn RawSend>,
    topic: Topic,
}

impl RawPublisher {
    pub fn new(node: &Node<ipc::Service>, topic: Topic, sizes: Sizes) -> Result<Self, BusError> {
        fn make<T: msgs::Message + Debug + ZeroCopySend + 'static>(
            node: &Node<ipc::Service>,
            topic: Topic,
            sizes: Sizes,
        ) -> Result<Box<dyn RawSend>, BusError> {
            Ok(Box::new(Publisher::<T>::new(node, topic, sizes)?))
        }
        Ok(RawPublisher { port: typed!(topic, make, node, topic, sizes)?, topic })
    }

    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// Checks `bytes` (size, schema version, topic) and publishes them in place, as
    /// [`Publisher::publish_in_place`]; returns how many subscribers received them.
    pub fn publish(&self, bytes: &[u8]) -> Result<usize, RawPublishError> {
        self.port.publish(bytes)
    }
}

/// Why [`Waiter::wait`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// An attached subscriber or listener was notified: drain them.
    Data,
    Timeout,
    /// SIGINT or SIGTERM arrived; every wait from then on reports it ([`termination_flag`]).
    Terminate,
}

type AttachmentId = WaitSetAttachmentId<ipc::Service>;

/// Sleeps until one of the attached ports is notified, a timeout passes or a termination signal
/// arrives (iceoryx2's `WaitSet`).
pub struct Waiter {
    waitset: WaitSet<ipc::Service>,
    listeners: RefCell<BTreeMap<AttachmentId, Rc<Listener>>>,
    domain: String,
}

/// Keeps a port attached to its [`Waiter`]; dropping it detaches the port.
pub struct Attachment<'w, 'a> {
    guard: WaitSetGuard<'w, 'a, ipc::Service>,
    waiter: &'w Waiter,
}

impl Drop for Attachment<'_, '_> {
    fn drop(&mut self) {
        self.waiter.listeners.borrow_mut().remove(&WaitSetAttachmentId::from_guard(&self.guard));
    }
}

impl Waiter {
    pub fn new(domain: &Domain) -> Result<Self, BusError> {
        // Before the first wait, so that the request is kept from the start.
        termination_flag();
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| domain.err(format!("creating a wait set: {e:?}")))?;
        Ok(Waiter { waitset, listeners: RefCell::new(BTreeMap::new()), domain: domain.name.clone() })
    }

    /// Attaches `port`; it stays attached while the returned [`Attachment`] lives.
    pub fn attach<'w, 'a>(&'w self, port: &'a impl Attachable) -> Result<Attachment<'w, 'a>, BusError> {
        let listener = port.listener();
        let guard = self.waitset.attach_notification(listener.as_ref()).map_err(|e| BusError::Domain {
            domain: self.domain.clone(),
            message: format!("attaching a listener to the wait set: {e:?}"),
        })?;
        self.listeners.borrow_mut().insert(WaitSetAttachmentId::from_guard(&guard), Rc::clone(listener));
        Ok(Attachment { guard, waiter: self })
    }

    /// Blocks until an attached port is notified, `timeout` passes, or SIGINT/SIGTERM.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        if termination_requested() {
            return Ok(Wake::Terminate);
        }
        let listeners = self.listeners.borrow();
        let mut notified = false;
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if let Some(listener) = listeners.get(&id) {
                        // Drain the notifications: the reactor is level-triggered and would wake
                        // at once again. Data sent after this drain notifies anew, data sent
                        // before it is found by the caller's receive loop: no wake-up is lost.
                        let _ = listener.try_wait(|_| {});
                        notified = true;
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|e| BusError::Domain {
                domain: self.domain.clone(),
                message: format!("waiting: {e:?}"),
            })?;
        Ok(match result {
            WaitSetRunResult::TerminationRequest => Wake::Terminate,
            // Any signal ends the wait early (EINTR), not only SIGINT and SIGTERM: a process
            // stopped by SIGSTOP and continued by SIGCONT wakes this way too, and must go on.
            _ if termination_requested() => Wake::Terminate,
            _ if notified => Wake::Data,
            _ => Wake::Timeout,
        })
    }
}

/// The flag SIGINT and SIGTERM set, and that stays set: the first call installs its handlers.
///
/// iceoryx2's own handlers keep only the last signal a process got, so a SIGCONT that follows a
/// SIGTERM takes the request back: a process stopped (SIGSTOP) while the launcher asked it to
/// end, then continued, ran on until its SIGKILL, and a recorder's file was left without its
/// end. iceoryx2 installs its handlers the first time it is asked about a termination request,
/// replacing whatever was there; so it is asked here first, and signal-hook's handlers,
/// registered after, chain to them: both see the signal.
pub fn termination_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    Arc::clone(FLAG.get_or_init(|| {
        let already = SignalHandler::termination_requested();
        let flag = Arc::new(AtomicBool::new(already));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Fails only for the signals signal-hook forbids (SIGKILL, SIGSTOP, ...).
            signal_hook::flag::register(signal, Arc::clone(&flag))
                .expect("SIGINT and SIGTERM can be handled");
        }
        flag
    }))
}

/// Whether SIGINT or SIGTERM has arrived ([`termination_flag`]).
pub fn termination_requested() -> bool {
    termination_flag().load(Ordering::SeqCst)
}

/// Names of the environment variables the launcher sets for each child.
pub const ENV_RUN: &str = "REORIENT_RUN";
pub const ENV_PROCESS: &str = "REORIENT_PROCESS";
pub const ENV_PROCESS_INDEX: &str = "REORIENT_PROCESS_INDEX";

/// At most this many processes per launch file: the lifecycle event ids encode the index.
pub const MAX_PROCESSES: usize = 32;

/// What the launcher tells a child about itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProcessEnv {
    /// The domain name of the run.
    pub run: String,
    pub name: String,
    /// Position in the launch file; the lifecycle index.
    pub index: usize,
}

impl ProcessEnv {
    pub fn from_env() -> Result<Self, BusError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// As [`ProcessEnv::from_env`], reading variables through `lookup` (tests need not mutate
    /// their own environment).
    pub fn from_lookup(lookup: impl Fn(&str) -> Option<String>) -> Result<Self, BusError> {
        let get = |variable: &'static str| {
            lookup(variable).filter(|v| !v.is_empty()).ok_or_else(|| BusError::Env {
                variable,
                message: "not set; this process is started by `reorient launch`".into(),
            })
        };
        let (run, name, index) = (get(ENV_RUN)?, get(ENV_PROCESS)?, get(ENV_PROCESS_INDEX)?);
        let index =
            index.parse::<usize>().ok().filter(|i| *i < MAX_PROCESSES).ok_or_else(|| BusError::Env {
                variable: ENV_PROCESS_INDEX,
                message: format!("{index:?} is not an index below {MAX_PROCESSES}"),
            })?;
        Ok(ProcessEnv { run, name, index })
    }
}

/// A lifecycle signal; encoded with the process index as `index * 4 + signal`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    Ready = 0,
    Heartbeat = 1,
    /// Sent by the launcher once a restarted process is ready again.
    Restarted = 2,
    /// Sent by the executor once the simulated world of the episode whose `scene_truth` it just
    /// received is built: lock-step camera replay captures the frame only then, as a real
    /// camera sees a world that already exists.
    WorldReady = 3,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LifecycleEvent {
    pub index: usize,
    pub signal: Signal,
}

const LIFECYCLE: &str = "reorient/lifecycle";

fn lifecycle_event(domain: &Domain, node: &Node<ipc::Service>) -> Result<EventService, BusError> {
    let name: ServiceName =
        LIFECYCLE.try_into().map_err(|e| domain.err(format!("{LIFECYCLE}: service name: {e:?}")))?;
    // Every process, the launcher, camera-replay and tests hold ports here; restarts of crashed
    // processes add nodes until they are cleaned, hence the margin.
    node.service_builder(&name)
        .event()
        .max_notifiers(2 * MAX_PROCESSES)
        .max_listeners(16)
        .max_nodes(3 * MAX_PROCESSES)
        .event_id_max_value(MAX_PROCESSES * 4 - 1)
        .open_or_create()
        .map_err(|e| domain.err(format!("{LIFECYCLE}: opening the event service: {e:?}")))
}

fn notify(notifier: &Notifier, domain: &str, index: usize, signal: Signal) -> Result<(), BusError> {
    if index >= MAX_PROCESSES {
        return Err(BusError::Domain {
            domain: domain.into(),
            message: format!("{LIFECYCLE}: process index {index} is not below {MAX_PROCESSES}"),
        });
    }
    notifier.notify_with_custom_event_id(EventId::new(index * 4 + signal as usize)).map(|_| ()).map_err(|e| {
        BusError::Domain {
            domain: domain.into(),
            message: format!("{LIFECYCLE}: {signal:?} of {index}: {e:?}"),
        }
    })
}

/// A process's side of the lifecycle protocol.
pub struct Lifecycle {
    notifier: Notifier,
    index: usize,
    domain: String,
}

impl Lifecycle {
    pub fn new(domain: &Domain, node: &Node<ipc::Service>, index: usize) -> Result<Self, BusError> {
        let notifier = lifecycle_event(domain, node)?
            .notifier_builder()
            .create()
            .map_err(|e| domain.err(format!("{LIFECYCLE}: notifier: {e:?}")))?;
        Ok(Lifecycle { notifier, index, domain: domain.name.clone() })
    }

    /// Subscribed, loaded, able to work: dependents may start.
    pub fn ready(&self) -> Result<(), BusError> {
        notify(&self.notifier, &self.domain, self.index, Signal::Ready)
    }

    pub fn heartbeat(&self) -> Result<(), BusError> {
        notify(&self.notifier, &self.domain, self.index, Signal::Heartbeat)
    }

    /// The world of the latest `scene_truth` is built ([`Signal::WorldReady`]).
    pub fn world_ready(&self) -> Result<(), BusError> {
        notify(&self.notifier, &self.domain, self.index, Signal::WorldReady)
    }
}

/// Signals of processes in another domain, notified here as if their own (a bridge between
/// hosts passes on the other hosts' signals with it).
pub struct LifecycleRelay {
    notifier: Notifier,
    domain: String,
}

impl LifecycleRelay {
    pub fn new(domain: &Domain, node: &Node<ipc::Service>) -> Result<Self, BusError> {
        let notifier = lifecycle_event(domain, node)?
            .notifier_builder()
            .create()
            .map_err(|e| domain.err(format!("{LIFECYCLE}: notifier: {e:?}")))?;
        Ok(LifecycleRelay { notifier, domain: domain.name.clone() })
    }

    pub fn relay(&self, event: LifecycleEvent) -> Result<(), BusError> {
        notify(&self.notifier, &self.domain, event.index, event.signal)
    }
}

/// The launcher's (or any observer's) side: receives every process's signals.
pub struct LifecycleListener {
    listener: Rc<Listener>,
    notifier: Notifier,
    domain: String,
}

impl LifecycleListener {
    pub fn new(domain: &Domain, node: &Node<ipc::Service>) -> Result<Self, BusError> {
        let service = lifecycle_event(domain, node)?;
        let listener = service
            .listener_builder()
            .create()
            .map_err(|e| domain.err(format!("{LIFECYCLE}: listener: {e:?}")))?;
        let notifier = service
            .notifier_builder()
            .create()
            .map_err(|e| domain.err(format!("{LIFECYCLE}: notifier: {e:?}")))?;
        Ok(LifecycleListener { listener: Rc::new(listener), notifier, domain: domain.name.clone() })
    }

    /// Waits up to `timeout` for signals and returns all that arrived (none on timeout or when a
    /// signal interrupted the wait). Repeats of one signal by one process since the last call
    /// arrive as one event.
    pub fn wait(&self, timeout: Duration) -> Result<Vec<LifecycleEvent>, BusError> {
        let mut events = Vec::new();
        let decode = |a: EventActivation| {
            let id = a.id.as_value();
            let signal = match id % 4 {
                0 => Signal::Ready,
                1 => Signal::Heartbeat,
                2 => Signal::Restarted,
                _ => Signal::WorldReady,
            };
            events.push(LifecycleEvent { index: id / 4, signal });
        };
        let result = if timeout.is_zero() {
            self.listener.try_wait(decode)
        } else {
            self.listener.timed_wait(decode, timeout)
        };
        match result {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(events),
            Err(e) => Err(BusError::Domain {
                domain: self.domain.clone(),
                message: format!("{LIFECYCLE}: wait: {e:?}"),
            }),
        }
    }

    /// Tells every lifecycle listener that process `index` was restarted and is ready again.
    pub fn notify_restarted(&self, index: usize) -> Result<(), BusError> {
        notify(&self.notifier, &self.domain, index, Signal::Restarted)
    }
}

impl Attachable for LifecycleListener {
    fn listener(&self) -> &Rc<Listener> {
        &self.listener
    }
}
