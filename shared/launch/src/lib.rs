//! The process graph: `launch.toml` and the supervisor that runs it.
//!
//! # The launch file
//!
//! ```toml
//! [run]
//! budget_ms = 1000            # planning budget per episode (frame captured -> executable plan)
//! startup_timeout_ms = 60000  # each process must report ready within this (default 60000)
//! episode_timeout_ms = 120000 # camera-replay gives up on an episode after this (default 120000)
//! shutdown_timeout_ms = 10000 # per process: SIGTERM, then SIGKILL after this (default 10000)
//!
//! [record]                    # optional
//! path = "runs/{run}.mcap"    # default output of `reorient launch` without --record; "" = none
//! foxglove = true             # also write the Foxglove-viewable channels
//!
//! [[process]]                 # one table per process, 1 to 32 of them
//! name = "executor"           # letters, digits, '-', '_'; unique; the log prefix `[executor]`
//! command = "reorient-executor"
//! args = ["--planner", "{planner}"]
//! subscribes = ["pose_batch", "grasp_set", "scene_task", "scene_truth"]
//! publishes = ["outcome"]
//! after = ["recorder"]        # started once these have reported ready
//! restart = { policy = "on-failure", max_restarts = 3, backoff_ms = 200 }
//! required = false            # true: the run ends when this process ends (failed if non-zero)
//! ends_run = false            # exactly one process has true: its exit 0 ends the run
//! env = { RUST_BACKTRACE = "1" }
//! shutdown_timeout_ms = 60000 # optional: this process's own SIGTERM-to-SIGKILL deadline
//! ```
//!
//! - **command**: containing a `/`, a path relative to the launch file's directory; otherwise
//!   looked up first in the directory of the running `reorient` executable (its sibling
//!   binaries in `target/release/`), then on `PATH`.
//! - **Placeholders** in `args` and `env` values: `{run}` (the run's name and, on one host, its
//!   iceoryx2 domain),
//!   `{record}` (the recording path), `{episodes}`, `{planner}`. `record.path` may use `{run}`.
//!   Any other `{...}` is an error.
//! - **Topics** (`subscribes`, `publishes`): `rgbd_frame`, `task_prompt`, `scene_truth`,
//!   `scene_task`, `grasp_set`, `pose_batch`, `outcome`. Every subscribed topic needs a
//!   publisher among the processes.
//! - **restart**: `"never"` (default), `"on-failure"` (3 restarts, 200 ms), or the table form.
//!   After a non-zero exit or a crash the process is restarted after `backoff_ms`, doubled each
//!   time, at most `max_restarts` times; then it has failed for good, and the run ends, failed
//!   (a process that dies at once on every start ends the run in one line naming it).
//! - **after** must name other processes and form no cycle. Start order: every process after
//!   its `after`, otherwise in file order.
//! - Unknown keys are errors. Every error reads ``launch.toml:LINE: field `process[2].restart`: ...``.
//!
//! # A graph across hosts
//!
//! ```toml
//! [host.arm]                  # one table per host: 1-12 letters, digits, '-'
//! listen = ["quic/10.0.0.2:7447"]   # Zenoh endpoints its bridge listens on
//! ca = "certs/ca.pem"         # optional: the deployment's CA, this host's certificate and key
//! certificate = "certs/arm.pem"     #   (all three or none; relative to the launch file;
//! key = "certs/arm.key"             #   else from `reorient launch --certs DIR`)
//! [host.gpu]
//! connect = ["quic/10.0.0.2:7447"]  # ...and connects to (another host's listen)
//!
//! [[process]]
//! name = "perception"
//! host = "gpu"                # with [host.*] tables, every process names its host
//! ```
//!
//! Each host runs its processes in its own iceoryx2 domain, `<run>-<host>`, under a launcher of
//! its own (`reorient launch FILE --host NAME --run RUN`; without `--host`, one per host on this
//! machine). Every host gets a bridge process, `bridge-<host>` (the `reorient-bridge` binary),
//! started before its other processes: it carries the topics published on its host and
//! subscribed on another (and back) over Zenoh, byte for byte, and the lifecycle signals, so
//! `after` may name another host's process. A topic's publishers must all be on one host; the
//! run ends with the ending process's host, and the other hosts end when its bridge leaves. See
//! [`Config::with_bridges`] and the `bridge` crate.
//!
//! Endpoints are all authenticated, `quic/` or `tls/` (mutual TLS: each host presents a
//! certificate of the deployment's CA whose common name is its name, made by `reorient certs`,
//! and may publish only its own topics), or all `tcp/`, which carries no identity and is allowed
//! on loopback addresses only. `quic/` is the one to use: zenoh 1.10.2's `tls/` link can lose a
//! message (docs/decisions.md).
//!
//! # What a process sees
//!
//! Each child gets `REORIENT_RUN` (the domain), `REORIENT_PROCESS` (its name) and
//! `REORIENT_PROCESS_INDEX` (its position in the file) besides its `env`; it reads them with
//! [`bus::ProcessEnv::from_env`] and reports with [`bus::Lifecycle::ready`] once it has
//! subscribed and loaded what it needs. Its stdout and stderr reach the launcher's output line
//! by line, prefixed `[name] `. It runs in its own process group: Ctrl-C reaches the launcher,
//! which stops the children with SIGTERM in reverse start order (a child sees it as
//! [`bus::Wake::Terminate`]), and SIGKILL after `shutdown_timeout_ms` (the process's own,
//! else the run's): the recorder, started first, is stopped last with a longer deadline, so it
//! writes what every producer published.
//!
//! Main types: [`Config`] (a checked launch file, [`ProcessSpec`] per process),
//! [`Supervisor`] (starts, supervises and stops the graph; [`Event`]s from
//! [`Supervisor::poll`], a [`ShutdownReport`] of how each process [`Ending`]ed).
//! [`watch`]: what the launcher sees of a run through its own subscribers, an account of
//! every episode and the messages published per topic, held against the recording.
//!
//! # Driving a run
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::atomic::Ordering;
//! let config = launch::Config::load("launch.toml".as_ref())?;
//! let vars = launch::Vars { run: "run-1".into(), record: "runs/run-1.mcap".into(), ..Default::default() };
//! let stop = launch::interrupted();
//! let mut sup = launch::Supervisor::new(config, vars, launch::stdout_sink())?;
//! 'run: while !stop.load(Ordering::Relaxed) {
//!     for event in sup.poll(std::time::Duration::from_millis(100))? {
//!         if event == launch::Event::RunEnded { break 'run; }
//!     }
//! }
//! let report = sup.shutdown()?;
//! std::process::exit(if report.failed { 1 } else { 0 });
//! # }
//! ```

pub mod chaos;
mod config;
mod supervisor;
pub mod watch;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

pub use config::{
    BRIDGE_COMMAND, Config, ConfigError, Crossings, HostCertificates, HostSpec, MAX_HOST_NAME, PLACEHOLDERS,
    ProcessSpec, RecordSettings, Restart, RunSettings, Transport, bridge_name, domain_name, expand,
    is_loopback, topic_name,
};
pub use supervisor::{
    Ending, Event, LaunchError, LogLine, LogSink, ShutdownReport, Supervisor, Vars, stdout_sink,
};

/// Set once SIGINT or SIGTERM arrives, and set for good ([`bus::termination_flag`]); the
/// caller's loop checks it.
pub fn interrupted() -> Arc<AtomicBool> {
    bus::termination_flag()
}
