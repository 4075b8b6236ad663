//! Starting, watching, restarting and stopping the processes of a [`Config`].

use std::fmt;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::{Domain, LifecycleListener, Signal};

use crate::config::{Config, ConfigError, Restart, expand};

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("process `{process}`: command `{command}` not found; looked in {looked}")]
    MissingBinary { process: String, command: String, looked: String },
    #[error("process `{process}`: {field}: {message}")]
    Expand { process: String, field: String, message: String },
    #[error("process `{process}`: starting {path}: {source}")]
    Spawn { process: String, path: PathBuf, source: std::io::Error },
    #[error("process `{process}`: not ready within startup_timeout_ms = {ms}")]
    StartupTimeout { process: String, ms: u64 },
    #[error("process `{process}`: {what}: {source}")]
    Process { process: String, what: &'static str, source: std::io::Error },
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Host(String),
}

/// `[run] episode_timeout_ms`, for camera-replay.
pub const ENV_EPISODE_TIMEOUT_MS: &str = "REORIENT_EPISODE_TIMEOUT_MS";

/// `[run] startup_timeout_ms`, for a bridge waiting for the other hosts.
pub const ENV_STARTUP_TIMEOUT_MS: &str = "REORIENT_STARTUP_TIMEOUT_MS";

/// Values of the placeholders in `args` and `env`.
#[derive(Clone, Debug, Default)]
pub struct Vars {
    /// The run's name: its iceoryx2 domain (`REORIENT_RUN`) in a one-host graph; with hosts,
    /// shared by every host's launcher, each host's domain being [`crate::domain_name`].
    pub run: String,
    /// The host this launcher runs, in a graph with hosts (empty otherwise).
    pub host: String,
    /// The recording's path.
    pub record: String,
    pub episodes: String,
    pub planner: String,
    /// What the robot knows: `belief` or `oracle`.
    pub regime: String,
    /// The scene set camera-replay reads.
    pub scenes: String,
    /// `[run] budget_ms`.
    pub budget_ms: String,
    /// The world: `realistic` or `ideal`.
    pub world: String,
}

impl Vars {
    fn get(&self, name: &str) -> Option<String> {
        Some(match name {
            "run" => &self.run,
            "record" => &self.record,
            "episodes" => &self.episodes,
            "planner" => &self.planner,
            "regime" => &self.regime,
            "scenes" => &self.scenes,
            "budget_ms" => &self.budget_ms,
            "world" => &self.world,
            _ => return None,
        })
        .cloned()
    }
}

/// One line a child wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogLine {
    pub process: String,
    pub stderr: bool,
    pub text: String,
}

impl fmt::Display for LogLine {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "[{}] {}", self.process, self.text)
    }
}

/// Where children's lines go; called from one reader thread per child stream.
pub type LogSink = Arc<dyn Fn(LogLine) + Send + Sync>;

/// Prints each line, prefixed, to stdout (locked per line so lines never interleave).
pub fn stdout_sink() -> LogSink {
    Arc::new(|line| {
        let _ = writeln!(std::io::stdout().lock(), "{line}");
    })
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    Started {
        name: String,
        pid: u32,
    },
    Ready {
        name: String,
    },
    /// Another host's process reported ready (its bridge relayed the signal).
    ReadyElsewhere {
        name: String,
    },
    Exited {
        name: String,
        status: ExitStatus,
    },
    Restarting {
        name: String,
        attempt: u32,
        after_ms: u64,
    },
    FailedForGood {
        name: String,
        status: ExitStatus,
    },
    /// The `ends_run` process exited 0, or the run cannot go on (a required process exited, a
    /// process failed for good while others wait for it). Call [`Supervisor::shutdown`].
    RunEnded,
}

/// How a process ended, as [`Supervisor::shutdown`] reports it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Ending {
    NeverStarted,
    /// Another host's launcher runs it.
    OtherHost,
    /// Exited on its own before the shutdown (for good, if it had restarts left).
    Exited(ExitStatus),
    /// Exited after SIGTERM.
    Terminated(ExitStatus),
    /// Ignored SIGTERM for `shutdown_timeout_ms` and was SIGKILLed.
    Killed,
}

#[derive(Clone, Debug)]
pub struct ShutdownReport {
    pub processes: Vec<(String, Ending)>,
    /// See [`Supervisor::failed`].
    pub failed: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Waiting,
    Starting(Instant),
    Ready,
    Backoff(Instant, ExitStatus),
    Exited(ExitStatus),
    Failed(ExitStatus),
}

struct Proc {
    /// Started by this launcher; otherwise on another host, known only by its lifecycle signals.
    local: bool,
    path: PathBuf,
    args: Vec<String>,
    env: Vec<(String, String)>,
    state: State,
    child: Option<Child>,
    restarts: u32,
    ever_ready: bool,
    readers: Vec<JoinHandle<()>>,
}

/// Runs the process graph. Drive it with [`Supervisor::poll`] until [`Event::RunEnded`] (or
/// Ctrl-C, see [`crate::interrupted`]), then call [`Supervisor::shutdown`]. Children still
/// alive when it is dropped are SIGKILLed. Call `poll` from a thread that lives as long as the
/// run (the main thread): children, restarts included, are spawned there and get SIGTERM when
/// that thread ends (`PR_SET_PDEATHSIG`), so a killed launcher leaves no orphans.
pub struct Supervisor {
    config: Config,
    // Dropped by `shutdown` (port before node) so that the domain is left empty.
    lifecycle: Option<LifecycleListener>,
    node: Option<bus::IpcNode>,
    domain: Domain,
    procs: Vec<Proc>,
    order: Vec<usize>,
    started: Vec<usize>,
    log: LogSink,
    failed: bool,
    run_ended: bool,
    shut_down: bool,
}

/// How often children are reaped while nothing else wakes the supervisor. Exits are noticed by
/// `try_wait`, so the supervisor wakes this often; everything else is event-driven.
const REAP_INTERVAL: Duration = Duration::from_millis(50);

impl Supervisor {
    /// Resolves every command and expands every placeholder (failing before anything starts),
    /// and opens the lifecycle service in the run's domain. Starts nothing: `poll` does.
    ///
    /// A graph with hosts runs one host per supervisor (`vars.host`), in the host's own domain,
    /// with the bridges of [`Config::with_bridges`]; the other hosts' processes are only
    /// watched for their ready signals (which their bridges relay), for `after`.
    pub fn new(config: Config, vars: Vars, log: LogSink) -> Result<Self, LaunchError> {
        let host = match (config.hosts.is_empty(), vars.host.as_str()) {
            (true, "") => None,
            (true, h) => return Err(LaunchError::Host(format!("--host {h}: the launch file has no hosts"))),
            (false, "") => {
                return Err(LaunchError::Host(format!(
                    "the launch file has hosts ({}): a supervisor runs one of them",
                    config.host_names()
                )));
            }
            (false, h) if config.host(h).is_none() => {
                return Err(LaunchError::Host(format!(
                    "--host {h}: not a host of the launch file ({})",
                    config.host_names()
                )));
            }
            (false, h) => Some(h.to_string()),
        };
        let config = config.with_bridges();
        let domain = Domain::new(&crate::domain_name(&vars.run, host.as_deref()))?;
        let node = domain.node("launcher")?;
        let lifecycle = LifecycleListener::new(&domain, &node)?;
        let mut procs = Vec::new();
        for p in &config.processes {
            let local = host.is_none() || p.host == host;
            let exp = |field: String, text: &str| {
                expand(text, |n| vars.get(n)).map_err(|message| LaunchError::Expand {
                    process: p.name.clone(),
                    field,
                    message,
                })
            };
            let args = p.args.iter().enumerate().map(|(i, a)| exp(format!("args[{i}]"), a));
            let args = args.collect::<Result<_, LaunchError>>()?;
            let env = p.env.iter().map(|(k, v)| Ok((k.clone(), exp(format!("env.{k}"), v)?)));
            let env = env.collect::<Result<_, LaunchError>>()?;
            let path = if local {
                resolve(&p.command, &config.base_dir).map_err(|looked| LaunchError::MissingBinary {
                    process: p.name.clone(),
                    command: p.command.clone(),
                    looked,
                })?
            } else {
                PathBuf::new()
            };
            let state = State::Waiting;
            procs.push(Proc {
                local,
                path,
                args,
                env,
                state,
                child: None,
                restarts: 0,
                ever_ready: false,
                readers: vec![],
            });
        }
        let order = config.start_order();
        Ok(Supervisor {
            config,
            lifecycle: Some(lifecycle),
            node: Some(node),
            domain,
            procs,
            order,
            started: vec![],
            log,
            failed: false,
            run_ended: false,
            shut_down: false,
        })
    }

    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The run failed: a process failed for good (exited non-zero with no restart left).
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// Starts what may start, restarts what is due, reaps exits; returns as soon as something
    /// happened, or after `timeout` with no events.
    pub fn poll(&mut self, timeout: Duration) -> Result<Vec<Event>, LaunchError> {
        let deadline = Instant::now() + timeout;
        let mut events = Vec::new();
        loop {
            self.step(&mut events)?;
            let now = Instant::now();
            if !events.is_empty() || now >= deadline || self.shut_down {
                return Ok(events);
            }
            let wait = (deadline - now).min(REAP_INTERVAL);
            self.receive_signals(wait, &mut events)?;
        }
    }

    fn receive_signals(&mut self, wait: Duration, events: &mut Vec<Event>) -> Result<(), LaunchError> {
        let Some(lifecycle) = &self.lifecycle else { return Ok(()) };
        for s in lifecycle.wait(wait)? {
            let Some(p) = self.procs.get_mut(s.index) else { continue };
            if !p.local {
                // Another host's process: its first ready lets its dependents here start.
                if s.signal == Signal::Ready && !std::mem::replace(&mut p.ever_ready, true) {
                    p.state = State::Ready;
                    events.push(Event::ReadyElsewhere { name: self.config.processes[s.index].name.clone() });
                }
                continue;
            }
            // Heartbeats and our own Restarted notices need nothing here.
            if s.signal == Signal::Ready && matches!(p.state, State::Starting(_)) {
                p.state = State::Ready;
                events.push(Event::Ready { name: self.config.processes[s.index].name.clone() });
                if std::mem::replace(&mut p.ever_ready, true) {
                    lifecycle.notify_restarted(s.index)?;
                }
            }
        }
        Ok(())
    }

    fn step(&mut self, events: &mut Vec<Event>) -> Result<(), LaunchError> {
        if self.shut_down {
            return Ok(());
        }
        // A child that signals Ready and exits at once must be seen ready before it is reaped.
        self.receive_signals(Duration::ZERO, events)?;
        let now = Instant::now();
        for i in 0..self.procs.len() {
            let name = self.config.processes[i].name.clone();
            let Some(status) = self.try_reap(i)? else { continue };
            events.push(Event::Exited { name: name.clone(), status });
            let spec = &self.config.processes[i];
            let p = &mut self.procs[i];
            match spec.restart {
                _ if status.success() => p.state = State::Exited(status),
                Restart::OnFailure { max_restarts, backoff_ms } if p.restarts < max_restarts => {
                    let after_ms = backoff_ms.saturating_mul(1 << p.restarts.min(20));
                    p.restarts += 1;
                    p.state = State::Backoff(now + Duration::from_millis(after_ms), status);
                    events.push(Event::Restarting { name, attempt: p.restarts, after_ms });
                }
                _ => {
                    p.state = State::Failed(status);
                    self.failed = true;
                    events.push(Event::FailedForGood { name, status });
                }
            }
            // A process failed for good ends the run whatever its role: the graph is short of
            // it, and going on would only time every later episode out.
            let failed = matches!(self.procs[i].state, State::Failed(_));
            let ended = failed || matches!(self.procs[i].state, State::Exited(_));
            if ended && (spec.ends_run || spec.required || failed) {
                self.end_run(events);
            }
        }
        for i in 0..self.procs.len() {
            if let State::Starting(since) = self.procs[i].state {
                let ms = self.config.run.startup_timeout_ms;
                if now.duration_since(since) > Duration::from_millis(ms) {
                    return Err(LaunchError::StartupTimeout {
                        process: self.config.processes[i].name.clone(),
                        ms,
                    });
                }
            }
        }
        if self.run_ended {
            return Ok(());
        }
        for k in 0..self.order.len() {
            let i = self.order[k];
            let deps = &self.config.processes[i].after;
            let dep = |n: &String| self.config.index_of(n).map(|d| &self.procs[d]);
            let due = match self.procs[i].state {
                _ if !self.procs[i].local => false,
                State::Backoff(at, _) => now >= at,
                State::Waiting => deps.iter().all(|n| dep(n).is_some_and(|d| d.ever_ready)),
                _ => false,
            };
            if deps.iter().any(|n| dep(n).is_some_and(|d| matches!(d.state, State::Failed(_)))) {
                // It waits for a process that will never be ready again.
                self.end_run(events);
                return Ok(());
            }
            if due {
                let pid = self.spawn(i)?;
                events.push(Event::Started { name: self.config.processes[i].name.clone(), pid });
            }
        }
        Ok(())
    }

    fn end_run(&mut self, events: &mut Vec<Event>) {
        if !std::mem::replace(&mut self.run_ended, true) {
            events.push(Event::RunEnded);
        }
    }

    /// Reaps child `i` if it exited, and removes what its iceoryx2 nodes left: iceoryx2 sees a
    /// dead node only once its process is reaped, and a restart must not meet stale ports.
    fn try_reap(&mut self, i: usize) -> Result<Option<ExitStatus>, LaunchError> {
        let Some(child) = self.procs[i].child.as_mut() else { return Ok(None) };
        let status = child.try_wait().map_err(|source| LaunchError::Process {
            process: self.config.processes[i].name.clone(),
            what: "reaping",
            source,
        })?;
        if status.is_some() {
            self.procs[i].child = None;
            self.domain.cleanup_dead_nodes()?;
        }
        Ok(status)
    }

    fn spawn(&mut self, i: usize) -> Result<u32, LaunchError> {
        let spec = &self.config.processes[i];
        let p = &mut self.procs[i];
        let mut cmd = Command::new(&p.path);
        // Relative paths in args (scene sets, models) mean the same as in the launch file.
        cmd.current_dir(&self.config.base_dir)
            .args(&p.args)
            .envs(p.env.iter().map(|(k, v)| (k, v)))
            .env(bus::ENV_RUN, self.domain.name())
            .env(bus::ENV_PROCESS, &spec.name)
            .env(bus::ENV_PROCESS_INDEX, i.to_string())
            .env(ENV_EPISODE_TIMEOUT_MS, self.config.run.episode_timeout_ms.to_string())
            .env(ENV_STARTUP_TIMEOUT_MS, self.config.run.startup_timeout_ms.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            // Own process group: Ctrl-C in the terminal reaches only the launcher, which then
            // stops the graph in reverse start order instead of everything dying at once.
            .process_group(0);
        // SAFETY: the closure runs between fork and exec and only calls prctl, which is
        // async-signal-safe. It makes the child get SIGTERM should the launcher die without a
        // shutdown (the thread that spawned it exits), instead of running on orphaned.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(|source| LaunchError::Spawn {
            process: spec.name.clone(),
            path: p.path.clone(),
            source,
        })?;
        let pid = child.id();
        p.readers.retain(|r| !r.is_finished());
        let out = child.stdout.take().map(|s| Box::new(s) as Box<dyn Read + Send>);
        let err = child.stderr.take().map(|s| Box::new(s) as Box<dyn Read + Send>);
        for (stream, stderr) in [(out, false), (err, true)] {
            let Some(stream) = stream else { continue };
            let (log, process) = (Arc::clone(&self.log), spec.name.clone());
            p.readers.push(std::thread::spawn(move || forward(stream, &process, stderr, &*log)));
        }
        p.child = Some(child);
        p.state = State::Starting(Instant::now());
        if !self.started.contains(&i) {
            self.started.push(i);
        }
        Ok(pid)
    }

    /// SIGTERM to each live child in reverse start order (camera-replay first, the recorder
    /// last, so that every producer has stopped before it finishes its file), waiting for it
    /// to exit; SIGKILL when it has not within its `shutdown_timeout_ms` (the process's own,
    /// else the run's). Then reaps all and cleans dead nodes.
    pub fn shutdown(&mut self) -> Result<ShutdownReport, LaunchError> {
        self.shut_down = true;
        let mut endings: Vec<Ending> = self
            .procs
            .iter()
            .enumerate()
            .map(|(i, p)| match p.state {
                _ if !p.local => Ending::OtherHost,
                State::Exited(s) | State::Failed(s) | State::Backoff(_, s) => Ending::Exited(s),
                _ if !self.started.contains(&i) => Ending::NeverStarted,
                _ => Ending::Killed, // overwritten below if it exits in time
            })
            .collect();
        for &i in self.started.clone().iter().rev() {
            let Some(pid) = self.procs[i].child.as_ref().map(Child::id) else { continue };
            // SAFETY: kill(2) with a pid we spawned and have not reaped yet, so it is still ours.
            unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
            let spec = &self.config.processes[i];
            let timeout = spec.shutdown_timeout_ms.unwrap_or(self.config.run.shutdown_timeout_ms);
            let deadline = Instant::now() + Duration::from_millis(timeout);
            while Instant::now() < deadline {
                if let Some(status) = self.try_reap(i)? {
                    endings[i] = Ending::Terminated(status);
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            if let Some(mut child) = self.procs[i].child.take() {
                let name = &self.config.processes[i].name;
                let err = |what| move |source| LaunchError::Process { process: name.clone(), what, source };
                child.kill().map_err(err("SIGKILL"))?;
                child.wait().map_err(err("reaping"))?;
            }
        }
        self.lifecycle = None;
        self.node = None;
        self.domain.cleanup_dead_nodes()?;
        // Let the readers pass on the last lines; a grandchild holding a pipe must not hang us.
        let until = Instant::now() + Duration::from_secs(1);
        for r in self.procs.iter_mut().flat_map(|p| p.readers.drain(..)) {
            while !r.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(5));
            }
            if r.is_finished() {
                let _ = r.join();
            }
        }
        let names = self.config.processes.iter().map(|p| p.name.clone());
        Ok(ShutdownReport { processes: names.zip(endings).collect(), failed: self.failed })
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        for p in &mut self.procs {
            if let Some(mut child) = p.child.take() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
        let _ = self.domain.cleanup_dead_nodes();
    }
}

fn forward(stream: Box<dyn Read + Send>, process: &str, stderr: bool, log: &(dyn Fn(LogLine) + Send + Sync)) {
    let mut reader = BufReader::new(stream);
    let mut buf = Vec::new();
    while matches!(reader.read_until(b'\n', &mut buf), Ok(n) if n > 0) {
        let text = String::from_utf8_lossy(&buf).trim_end_matches(['\n', '\r']).to_string();
        log(LogLine { process: process.to_string(), stderr, text });
        buf.clear();
    }
}

/// The executable `command` names: with a `/`, relative to `base_dir`; otherwise in the
/// directory of the running executable (so `target/release/reorient` finds its sibling
/// binaries), then on `PATH`. The error lists where it looked.
fn resolve(command: &str, base_dir: &Path) -> Result<PathBuf, String> {
    let executable =
        |p: &Path| p.metadata().is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0);
    if command.contains('/') {
        let path = base_dir.join(command);
        return if executable(&path) { Ok(path) } else { Err(path.display().to_string()) };
    }
    let exe_dir = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_path_buf));
    let path_dirs =
        std::env::var_os("PATH").map(|p| std::env::split_paths(&p).collect::<Vec<_>>()).unwrap_or_default();
    let dirs: Vec<PathBuf> = exe_dir.into_iter().chain(path_dirs).collect();
    dirs.iter().map(|d| d.join(command)).find(|p| executable(p)).ok_or_else(|| {
        let list: Vec<_> = dirs.iter().map(|d| d.display().to_string()).collect();
        format!("{} (the launcher's directory, then PATH)", list.join(", "))
    })
}

impl Ending {
    /// The exit code or terminating signal, for reports.
    pub fn describe(&self) -> String {
        let status = |s: &ExitStatus| match (s.code(), s.signal()) {
            (Some(c), _) => format!("code {c}"),
            (None, Some(sig)) => format!("signal {sig}"),
            _ => "unknown status".into(),
        };
        match self {
            Ending::NeverStarted => "never started".into(),
            Ending::OtherHost => "runs on another host".into(),
            Ending::Exited(s) => format!("exited on its own ({})", status(s)),
            Ending::Terminated(s) => format!("stopped by SIGTERM ({})", status(s)),
            Ending::Killed => "still running at its shutdown deadline after SIGTERM, killed".into(),
        }
    }
}
