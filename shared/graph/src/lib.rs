//! What every process of the graph shares: joining the run's domain from the launcher's
//! environment, announcing readiness, sleeping until data arrives with a heartbeat in between,
//! the topics' service sizes (one place, so publishers and subscribers agree) and header
//! stamping. The camera-replay loop is the `replay` crate's.
//!
//! Main types: [`Process`] (a process's node, waiter and lifecycle), [`serve()`] (the two-input
//! serve loop of perception, grasp and the sampler), and [`sizes`] (every topic's service
//! sizes).

pub mod serve;

pub use serve::{Served, serve};

use std::time::{Duration, Instant};

use bus::{BusError, Domain, Lifecycle, ProcessEnv, Sizes, Waiter};
use msgs::Topic;

pub use bus::{Publisher, Subscriber, Wake};

/// Why a process stopped.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Msg(#[from] msgs::MsgError),
    #[error(transparent)]
    Stage(#[from] pipeline::PipelineError),
    #[error("{0}")]
    Other(String),
}

/// How often an idle process says it is alive.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// Service sizes of `topic`. Subscribers: every consumer in launch.toml, the recorder, and the
/// observers (the launcher or a test, the live view, a bridge). Buffers hold a few episodes:
/// lock-step replay keeps one in flight; the recorder counts sequence gaps if a burst ever
/// overflows one.
pub fn sizes(topic: Topic) -> Sizes {
    let buffer = match topic {
        Topic::RgbdFrame | Topic::SceneTask => 4,
        _ => 16,
    };
    Sizes { publishers: 2, subscribers: 8, nodes: 24, buffer, history: 0 }
}

/// A process of the graph: its place in the run and its iceoryx2 node.
pub struct Process {
    pub env: ProcessEnv,
    pub domain: Domain,
    pub node: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    lifecycle: Option<Lifecycle>,
    pub waiter: Waiter,
    last_beat: std::cell::Cell<Instant>,
}

impl Process {
    /// Joins the run the launcher started this process in (`REORIENT_*` variables).
    pub fn from_env() -> Result<Self, GraphError> {
        Self::new(ProcessEnv::from_env()?)
    }

    pub fn new(env: ProcessEnv) -> Result<Self, GraphError> {
        let domain = Domain::new(&env.run)?;
        let node = domain.node(&env.name)?;
        let lifecycle = Some(Lifecycle::new(&domain, &node, env.index)?);
        let waiter = Waiter::new(&domain)?;
        Ok(Process { env, domain, node, lifecycle, waiter, last_beat: std::cell::Cell::new(Instant::now()) })
    }

    /// A node in run `run` outside the launcher's graph (e.g. `reorient play` feeding a running
    /// graph): no lifecycle signals.
    pub fn standalone(run: &str, name: &str) -> Result<Self, GraphError> {
        let domain = Domain::new(run)?;
        let node = domain.node(name)?;
        let waiter = Waiter::new(&domain)?;
        let env = ProcessEnv { run: run.to_string(), name: name.to_string(), index: 0 };
        Ok(Process {
            env,
            domain,
            node,
            lifecycle: None,
            waiter,
            last_beat: std::cell::Cell::new(Instant::now()),
        })
    }

    pub fn publisher<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + msgs::Zeroable + 'static>(
        &self,
        topic: Topic,
    ) -> Result<Publisher<T>, GraphError> {
        Ok(Publisher::new(&self.node, topic, sizes(topic))?)
    }

    pub fn subscriber<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<Subscriber<T>, GraphError> {
        Ok(Subscriber::new(&self.node, topic, sizes(topic))?)
    }

    /// Subscribed and loaded: the launcher may start dependents.
    pub fn ready(&self) -> Result<(), GraphError> {
        match &self.lifecycle {
            Some(l) => Ok(l.ready()?),
            None => Ok(()),
        }
    }

    /// Tells camera replay that the world of the latest scene truth is built (executor).
    pub fn world_ready(&self) -> Result<(), GraphError> {
        match &self.lifecycle {
            Some(l) => Ok(l.world_ready()?),
            None => Ok(()),
        }
    }

    /// Sleeps until an attached port has data, `timeout` passes, or a termination signal; sends
    /// a heartbeat at least every [`HEARTBEAT`].
    pub fn wait(&self, timeout: Duration) -> Result<Wake, GraphError> {
        let wake = self.waiter.wait(timeout.min(HEARTBEAT))?;
        if let Some(l) = self.lifecycle.as_ref().filter(|_| self.last_beat.get().elapsed() >= HEARTBEAT) {
            l.heartbeat()?;
            self.last_beat.set(Instant::now());
        }
        Ok(wake)
    }
}

pub use pipeline::clock::stamp;

/// Runs `f`, printing its error as the process's last words and exiting non-zero.
pub fn main_with<E: std::fmt::Display>(
    name: &str,
    f: impl FnOnce() -> Result<(), E>,
) -> std::process::ExitCode {
    match f() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
