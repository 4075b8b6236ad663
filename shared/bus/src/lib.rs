//! The graph's transport over iceoryx2: one isolated domain per run, topics with explicitly
//! sized services, and publishing in place into loaned shared memory.
//!
//! - [`Domain`]: an iceoryx2 config whose file prefix is unique to the run, so parallel runs
//!   and tests never see each other's services.
//! - [`Sizes`]: publishers, subscribers, nodes, subscriber buffer and history, all explicit
//!   (iceoryx2's defaults, 2 publishers and a buffer of 2, are too small for a graph).
//! - [`publish_in_place`]: loans a sample, zeroes it where it lies, lets the caller fill it
//!   through `&mut T`, sends it. A 537 KB frame is never built on the stack or copied.

use std::fmt::Debug;

use iceoryx2::prelude::*;
use msgs::{Topic, Zeroable};

/// Transport errors, each naming the topic or domain.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("domain {domain:?}: {message}")]
    Domain { domain: String, message: String },
    #[error("{topic}: {message}")]
    Topic { topic: &'static str, message: String },
}

/// Service sizes of one topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    pub publishers: usize,
    pub subscribers: usize,
    pub nodes: usize,
    /// Samples a subscriber may hold unread before the oldest is overwritten... which the
    /// graph never lets happen: lock-step replay keeps at most one episode in flight.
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
        .open_or_create()
        .map_err(|e| err(format!("opening the service: {e:?}")))
}

/// A publisher of `topic` (message type `T`).
pub fn publisher<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    topic: Topic,
    sizes: Sizes,
) -> Result<iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>, BusError> {
    service::<T>(node, topic, sizes)?
        .publisher_builder()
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
