//! `launch.toml`: parsing and validation. Every error names the file, the line and the field.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use msgs::Topic;
use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A launch file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}:{line}: field `{field}`: {message}")]
    Field { file: String, line: usize, field: String, message: String },
    #[error("{file}:{line}: {message}")]
    Syntax { file: String, line: usize, message: String },
    #[error("reading {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Host(String),
}

/// The placeholders that `args`, `env` values and `record.path` may contain.
pub const PLACEHOLDERS: [&str; 8] =
    ["run", "record", "episodes", "planner", "regime", "scenes", "budget_ms", "world"];

/// A validated launch file.
#[derive(Clone, Debug)]
pub struct Config {
    /// Directory of the launch file: commands containing a `/` are relative to it.
    pub base_dir: PathBuf,
    pub run: RunSettings,
    pub record: RecordSettings,
    /// In file order; a process's index here is its lifecycle index.
    pub processes: Vec<ProcessSpec>,
    /// `[host.NAME]` tables, by name; empty: the whole graph runs in one iceoryx2 domain.
    pub hosts: Vec<HostSpec>,
}

/// One host of a graph that spans several: its processes share an iceoryx2 domain, and its
/// bridge joins that domain to the other hosts' over Zenoh.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostSpec {
    pub name: String,
    /// Zenoh endpoints (`quic/ADDRESS:PORT` or `tls/...`, or `tcp/` on loopback) the host's
    /// bridge listens on.
    pub listen: Vec<String>,
    /// Zenoh endpoints the host's bridge connects to (another host's `listen`).
    pub connect: Vec<String>,
    /// The host's certificate files, resolved against the launch file's directory; `None`:
    /// none named (a `tcp/` graph, or certificates given to the launcher with `--certs`).
    pub certificates: Option<HostCertificates>,
}

/// A host's PEM files for mutual TLS: the deployment's CA, the host's certificate (its common
/// name the host's name) and the host's key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostCertificates {
    pub ca: PathBuf,
    pub certificate: PathBuf,
    pub key: PathBuf,
}

/// How a graph's hosts are joined: every endpoint of a launch file is of one kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// Mutual TLS, over QUIC (`quic/`) or TCP (`tls/`): hosts authenticate each other with
    /// certificates of one CA.
    Tls,
    /// Plain TCP, allowed on loopback only: no authentication.
    LoopbackTcp,
}

/// Whether `address` (a host name or IP address, IPv6 in brackets or not) names this machine
/// only.
pub fn is_loopback(address: &str) -> bool {
    let bare = address.trim_start_matches('[').trim_end_matches(']');
    bare == "localhost" || bare.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// The command of the bridge process each host of a multi-host graph gets.
pub const BRIDGE_COMMAND: &str = "reorient-bridge";

/// Longest host name: the host's domain, `<run>-<host>`, must fit iceoryx2's 32 bytes.
pub const MAX_HOST_NAME: usize = 12;

/// The name of host `host`'s bridge process.
pub fn bridge_name(host: &str) -> String {
    format!("bridge-{host}")
}

/// The iceoryx2 domain of host `host` of run `run` (`run` itself for a one-host graph). A `-`
/// joins them: host names have none of iceoryx2's `_`, so no host's domain prefixes another's.
pub fn domain_name(run: &str, host: Option<&str>) -> String {
    match host {
        Some(h) => format!("{run}-{h}"),
        None => run.to_string(),
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    pub budget_ms: u64,
    /// The scene set `{scenes}` stands for unless the launch command names another (relative
    /// to the launch file).
    #[serde(default)]
    pub scenes: String,
    #[serde(default = "default_startup_ms")]
    pub startup_timeout_ms: u64,
    #[serde(default = "default_episode_ms")]
    pub episode_timeout_ms: u64,
    #[serde(default = "default_shutdown_ms")]
    pub shutdown_timeout_ms: u64,
}

fn default_startup_ms() -> u64 {
    60_000
}
fn default_episode_ms() -> u64 {
    120_000
}
fn default_shutdown_ms() -> u64 {
    10_000
}

#[derive(Clone, Debug, Default)]
pub struct RecordSettings {
    /// May contain `{run}`; empty means: do not record unless asked to.
    pub path: String,
    pub foxglove: bool,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Restart {
    Never,
    /// Restart after a non-zero exit, waiting `backoff_ms`, doubled each attempt, at most
    /// `max_restarts` times; then the process has failed for good.
    OnFailure {
        max_restarts: u32,
        backoff_ms: u64,
    },
}

#[derive(Clone, Debug)]
pub struct ProcessSpec {
    pub name: String,
    pub command: String,
    /// May contain placeholders; see [`expand`].
    pub args: Vec<String>,
    pub subscribes: Vec<Topic>,
    pub publishes: Vec<Topic>,
    pub after: Vec<String>,
    pub restart: Restart,
    pub required: bool,
    pub ends_run: bool,
    pub env: BTreeMap<String, String>,
    /// SIGTERM, then SIGKILL after this; `None`: the run's `shutdown_timeout_ms`. A recorder
    /// gets longer, to finish writing what it was given.
    pub shutdown_timeout_ms: Option<u64>,
    /// The host it runs on, in a graph with `[host.NAME]` tables (then every process has one).
    pub host: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    run: RunSettings,
    #[serde(default)]
    record: RawRecord,
    #[serde(default)]
    process: Vec<Spanned<RawProcess>>,
    #[serde(default)]
    host: BTreeMap<String, Spanned<RawHost>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHost {
    #[serde(default)]
    listen: Vec<Spanned<String>>,
    #[serde(default)]
    connect: Vec<Spanned<String>>,
    #[serde(default)]
    ca: Option<Spanned<String>>,
    #[serde(default)]
    certificate: Option<Spanned<String>>,
    #[serde(default)]
    key: Option<Spanned<String>>,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecord {
    #[serde(default)]
    path: Option<Spanned<String>>,
    #[serde(default)]
    foxglove: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProcess {
    name: Spanned<String>,
    command: Spanned<String>,
    #[serde(default)]
    args: Vec<Spanned<String>>,
    #[serde(default)]
    subscribes: Vec<Spanned<String>>,
    #[serde(default)]
    publishes: Vec<Spanned<String>>,
    #[serde(default)]
    after: Vec<Spanned<String>>,
    #[serde(default)]
    restart: Option<Restart>,
    #[serde(default)]
    required: bool,
    #[serde(default)]
    ends_run: Option<Spanned<bool>>,
    #[serde(default)]
    env: BTreeMap<String, Spanned<String>>,
    #[serde(default)]
    shutdown_timeout_ms: Option<u64>,
    #[serde(default)]
    host: Option<Spanned<String>>,
}

const RESTART_FORMS: &str =
    "\"never\", \"on-failure\" or { policy = \"on-failure\", max_restarts = N, backoff_ms = MS }";

// A hand-written visitor rather than an untagged enum: untagged enums replace every inner
// message with "did not match any variant", and the user needs to know which key was wrong.
impl<'de> Deserialize<'de> for Restart {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Restart;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a restart policy: {RESTART_FORMS}")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Restart, E> {
                policy(v, None, None).map_err(E::custom)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Restart, A::Error> {
                let (mut name, mut max, mut backoff) = (None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "policy" => name = Some(map.next_value::<String>()?),
                        "max_restarts" => max = Some(map.next_value::<u32>()?),
                        "backoff_ms" => backoff = Some(map.next_value::<u64>()?),
                        other => {
                            return Err(de::Error::unknown_field(
                                other,
                                &["policy", "max_restarts", "backoff_ms"],
                            ));
                        }
                    }
                }
                let name = name.ok_or_else(|| de::Error::missing_field("policy"))?;
                policy(&name, max, backoff).map_err(de::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

fn policy(name: &str, max: Option<u32>, backoff: Option<u64>) -> Result<Restart, String> {
    match name {
        "never" if max.is_none() && backoff.is_none() => Ok(Restart::Never),
        "never" => Err("policy \"never\" takes no max_restarts or backoff_ms".into()),
        "on-failure" => {
            Ok(Restart::OnFailure { max_restarts: max.unwrap_or(3), backoff_ms: backoff.unwrap_or(200) })
        }
        other => Err(format!("unknown restart policy `{other}`; allowed: {RESTART_FORMS}")),
    }
}

/// Topic names as written in launch files: the service name without `reorient/`.
pub fn topic_name(topic: Topic) -> &'static str {
    topic.name()
}

/// Replaces each `{name}` in `text` by `value(name)`; `None` means the placeholder is unknown.
pub fn expand(text: &str, mut value: impl FnMut(&str) -> Option<String>) -> Result<String, String> {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..].find('}').ok_or_else(|| format!("unclosed `{{` in {text:?}"))?;
        let name = &rest[open + 1..open + close];
        let known = || PLACEHOLDERS.map(|p| format!("{{{p}}}")).join(", ");
        out.push_str(
            &value(name).ok_or_else(|| format!("unknown placeholder `{{{name}}}`; known: {}", known()))?,
        );
        rest = &rest[open + close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn check_placeholders(text: &str) -> Result<(), String> {
    expand(text, |name| PLACEHOLDERS.contains(&name).then(String::new)).map(|_| ())
}

impl Config {
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        let mut config = Config::parse(&text, &path.display().to_string())?;
        config.base_dir =
            path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
        for c in config.hosts.iter_mut().filter_map(|h| h.certificates.as_mut()) {
            for file in [&mut c.ca, &mut c.certificate, &mut c.key] {
                *file = config.base_dir.join(&*file);
            }
        }
        Ok(config)
    }

    /// Parses `text`; `file_name` only labels errors, and `base_dir` is the current directory.
    pub fn parse(text: &str, file_name: &str) -> Result<Config, ConfigError> {
        let line = |span: Range<usize>| text[..span.start.min(text.len())].matches('\n').count() + 1;
        let field = |span: Range<usize>, field: String, message: String| ConfigError::Field {
            file: file_name.to_string(),
            line: line(span),
            field,
            message,
        };
        let raw: RawFile = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            let message = e.message().trim().to_string();
            match DeTable::parse(text).ok().and_then(|t| path_at(t.get_ref(), &span)) {
                Some(path) => field(span, path, message),
                None => ConfigError::Syntax { file: file_name.into(), line: line(span), message },
            }
        })?;

        let mut processes = Vec::new();
        let mut ends_run: Option<(usize, Range<usize>)> = None;
        let known_topics = || Topic::ALL.map(topic_name).join(", ");
        let topics = |list: &[Spanned<String>], what: &str, i: usize| {
            let mut out = Vec::new();
            for (j, t) in list.iter().enumerate() {
                let topic =
                    Topic::ALL.into_iter().find(|k| topic_name(*k) == t.get_ref()).ok_or_else(|| {
                        let message = format!("unknown topic `{}`; known: {}", t.get_ref(), known_topics());
                        field(t.span(), format!("process[{i}].{what}[{j}]"), message)
                    })?;
                out.push(topic);
            }
            Ok(out)
        };
        if raw.process.is_empty() || raw.process.len() > bus::MAX_PROCESSES {
            let message = format!("a launch file lists 1 to {} processes", bus::MAX_PROCESSES);
            return Err(field(0..0, "process".into(), message));
        }
        for (i, p) in raw.process.iter().enumerate() {
            let p = p.get_ref();
            let name = p.name.get_ref();
            if name.is_empty() || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_') {
                let message = format!("{name:?}: a process name is letters, digits, '-' or '_'");
                return Err(field(p.name.span(), format!("process[{i}].name"), message));
            }
            if let Some(first) = processes.iter().position(|q: &ProcessSpec| &q.name == name) {
                let message = format!("duplicate process name `{name}` (also process[{first}])");
                return Err(field(p.name.span(), format!("process[{i}].name"), message));
            }
            if p.command.get_ref().is_empty() {
                return Err(field(p.command.span(), format!("process[{i}].command"), "empty command".into()));
            }
            for (j, a) in p.args.iter().enumerate() {
                check_placeholders(a.get_ref())
                    .map_err(|m| field(a.span(), format!("process[{i}].args[{j}]"), m))?;
            }
            for (k, v) in &p.env {
                check_placeholders(v.get_ref())
                    .map_err(|m| field(v.span(), format!("process[{i}].env.{k}"), m))?;
            }
            if let Some(e) = p.ends_run.as_ref().filter(|e| *e.get_ref()) {
                if let Some((first, _)) = &ends_run {
                    let message = format!("only one process may end the run; process[{first}] already does");
                    return Err(field(e.span(), format!("process[{i}].ends_run"), message));
                }
                ends_run = Some((i, e.span()));
            }
            processes.push(ProcessSpec {
                name: name.clone(),
                command: p.command.get_ref().clone(),
                args: p.args.iter().map(|a| a.get_ref().clone()).collect(),
                subscribes: topics(&p.subscribes, "subscribes", i)?,
                publishes: topics(&p.publishes, "publishes", i)?,
                after: p.after.iter().map(|a| a.get_ref().clone()).collect(),
                restart: p.restart.clone().unwrap_or(Restart::Never),
                required: p.required,
                ends_run: p.ends_run.as_ref().is_some_and(|e| *e.get_ref()),
                shutdown_timeout_ms: p.shutdown_timeout_ms,
                env: p.env.iter().map(|(k, v)| (k.clone(), v.get_ref().clone())).collect(),
                host: p.host.as_ref().map(|h| h.get_ref().clone()),
            });
        }
        if ends_run.is_none() {
            let message = "no process has `ends_run = true`: the run would never end".into();
            return Err(field(raw.process[0].span(), "process".into(), message));
        }
        for (i, (p, raw_p)) in processes.iter().zip(&raw.process).enumerate() {
            for (j, (topic, t)) in p.subscribes.iter().zip(&raw_p.get_ref().subscribes).enumerate() {
                if !processes.iter().any(|q| q.publishes.contains(topic)) {
                    let message = format!("no process publishes `{}`", t.get_ref());
                    return Err(field(t.span(), format!("process[{i}].subscribes[{j}]"), message));
                }
            }
            for (j, a) in raw_p.get_ref().after.iter().enumerate() {
                if a.get_ref() == &p.name || !processes.iter().any(|q| &q.name == a.get_ref()) {
                    let message = format!("`{}` is not another process of this file", a.get_ref());
                    return Err(field(a.span(), format!("process[{i}].after[{j}]"), message));
                }
            }
        }
        let hosts = hosts_of(&raw, &processes, &field)?;
        let record_path = raw.record.path.as_ref();
        if let Some(path) = record_path {
            check_placeholders(path.get_ref()).map_err(|m| field(path.span(), "record.path".into(), m))?;
        }
        let config = Config {
            base_dir: PathBuf::from("."),
            run: raw.run,
            record: RecordSettings {
                path: record_path.map_or_else(String::new, |p| p.get_ref().clone()),
                foxglove: raw.record.foxglove,
            },
            processes,
            hosts,
        };
        if let Some(cycle) = config.find_cycle() {
            let names: Vec<_> = cycle.iter().map(|&i| config.processes[i].name.as_str()).collect();
            let at = raw.process[cycle[0]].get_ref().after.first().map_or(0..0, |a| a.span());
            let message = format!("`after` forms a cycle: {}", names.join(" -> "));
            return Err(field(at, format!("process[{}].after", cycle[0]), message));
        }
        Ok(config)
    }

    /// Process indices in start order: each after everything in its `after`, otherwise in file
    /// order (among the processes free to start, the earliest in the file goes first).
    pub fn start_order(&self) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.processes.len());
        while order.len() < self.processes.len() {
            let placed = |n: &String| order.iter().any(|&k: &usize| &self.processes[k].name == n);
            let next = (0..self.processes.len())
                .find(|i| !order.contains(i) && self.processes[*i].after.iter().all(placed));
            // Validation ruled out cycles; stop rather than loop should that ever break.
            let Some(next) = next else { break };
            order.push(next);
        }
        order
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.processes.iter().position(|p| p.name == name)
    }

    /// A cycle of `after` edges, as process indices with the first repeated at the end.
    fn find_cycle(&self) -> Option<Vec<usize>> {
        // Depth-first search; `stack` is the current path, `done` the fully explored nodes.
        fn visit(c: &Config, i: usize, stack: &mut Vec<usize>, done: &mut [bool]) -> Option<Vec<usize>> {
            if let Some(pos) = stack.iter().position(|&s| s == i) {
                let mut cycle = stack[pos..].to_vec();
                cycle.push(i);
                return Some(cycle);
            }
            if done[i] {
                return None;
            }
            stack.push(i);
            for dep in c.processes[i].after.iter().filter_map(|n| c.index_of(n)) {
                if let Some(cycle) = visit(c, dep, stack, done) {
                    return Some(cycle);
                }
            }
            stack.pop();
            done[i] = true;
            None
        }
        let mut done = vec![false; self.processes.len()];
        (0..self.processes.len()).find_map(|i| visit(self, i, &mut Vec::new(), &mut done))
    }
}

type FieldError<'a> = &'a dyn Fn(Range<usize>, String, String) -> ConfigError;

/// The `[host.NAME]` tables, checked against the processes: with hosts, every process names
/// one, each host can reach the others, and a topic's publishers are on one host (a bridge
/// forwards what its own host publishes, so a topic published on two would loop).
fn hosts_of(
    raw: &RawFile,
    processes: &[ProcessSpec],
    field: FieldError,
) -> Result<Vec<HostSpec>, ConfigError> {
    let mut hosts = Vec::new();
    // The graph's transport, and the first endpoint that set it (for the mixed-kind error).
    let mut transport: Option<(Transport, String)> = None;
    for (name, h) in &raw.host {
        let at = |what: &str| format!("host.{name}{what}");
        if name.is_empty()
            || name.len() > MAX_HOST_NAME
            || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
        {
            let message = format!("{name:?}: a host name is 1-{MAX_HOST_NAME} letters, digits or '-'");
            return Err(field(h.span(), at(""), message));
        }
        let mut endpoints = |list: &[Spanned<String>], what: &str| {
            let mut out = Vec::new();
            for (j, e) in list.iter().enumerate() {
                let text = e.get_ref();
                let here = at(&format!(".{what}[{j}]"));
                let parsed = match text.split_once('/') {
                    Some(("quic" | "tls", rest)) => Some((Transport::Tls, rest)),
                    Some(("tcp", rest)) => Some((Transport::LoopbackTcp, rest)),
                    _ => None,
                };
                let address = |rest: &str| {
                    let (address, port) = rest.rsplit_once(':')?;
                    (!address.is_empty() && port.parse::<u16>().is_ok()).then(|| address.to_string())
                };
                let Some((kind, address)) = parsed.and_then(|(kind, rest)| Some((kind, address(rest)?)))
                else {
                    let message = format!(
                        "{text:?}: a Zenoh endpoint here is quic/ADDRESS:PORT or tls/ADDRESS:PORT, or tcp/ADDRESS:PORT on loopback"
                    );
                    return Err(field(e.span(), here, message));
                };
                if kind == Transport::LoopbackTcp && !is_loopback(&address) {
                    let message = format!(
                        "{text:?}: plain tcp/ is for loopback only (127.0.0.1, ::1, localhost): it lets \
                         anyone who can reach the port in; across machines use quic/ with certificates \
                         (`reorient certs`)"
                    );
                    return Err(field(e.span(), here, message));
                }
                match transport {
                    Some((other, ref first)) if other != kind => {
                        let message = format!(
                            "{text:?}: the graph's endpoints are all authenticated (quic/, tls/) or all tcp/, and {first} is the other kind"
                        );
                        return Err(field(e.span(), here, message));
                    }
                    Some(_) => {}
                    None => transport = Some((kind, format!("{here} ({text:?})"))),
                }
                out.push(text.clone());
            }
            Ok(out)
        };
        let h_ref = h.get_ref();
        let listen = endpoints(&h_ref.listen, "listen")?;
        let connect = endpoints(&h_ref.connect, "connect")?;
        let files = [("ca", &h_ref.ca), ("certificate", &h_ref.certificate), ("key", &h_ref.key)];
        let named: Vec<&str> = files.iter().filter(|(_, f)| f.is_some()).map(|(n, _)| *n).collect();
        let certificates = match (&h_ref.ca, &h_ref.certificate, &h_ref.key) {
            (Some(ca), Some(certificate), Some(key)) => {
                // Relative to the launch file's directory, which `Config::load` resolves.
                let path = |p: &Spanned<String>| PathBuf::from(p.get_ref());
                Some(HostCertificates { ca: path(ca), certificate: path(certificate), key: path(key) })
            }
            (None, None, None) => None,
            _ => {
                let message = format!(
                    "names {} of `ca`, `certificate` and `key`: a host's certificate files are given all three or none",
                    named.join(" and ")
                );
                return Err(field(h.span(), at(""), message));
            }
        };
        let host = HostSpec { name: name.clone(), listen, connect, certificates };
        if raw.host.len() > 1 && host.listen.is_empty() && host.connect.is_empty() {
            let message =
                "a host of several needs `listen` or `connect` endpoints to reach the others".into();
            return Err(field(h.span(), at(""), message));
        }
        hosts.push(host);
    }
    if transport.is_some_and(|(t, _)| t == Transport::LoopbackTcp) {
        for ((name, h), host) in raw.host.iter().zip(&hosts) {
            if host.certificates.is_some() {
                let message =
                    "certificate files are for quic/ and tls/ endpoints; this graph's are tcp/".to_string();
                return Err(field(h.span(), format!("host.{name}"), message));
            }
        }
    }
    let known = || hosts.iter().map(|h| h.name.as_str()).collect::<Vec<_>>().join(", ");
    for (i, (p, raw_p)) in processes.iter().zip(&raw.process).enumerate() {
        let raw_p = raw_p.get_ref();
        match (&raw_p.host, hosts.is_empty()) {
            (Some(h), true) => {
                let message = format!("host `{}`, but the file has no `[host.NAME]` tables", h.get_ref());
                return Err(field(h.span(), format!("process[{i}].host"), message));
            }
            (Some(h), false) if !hosts.iter().any(|k| &k.name == h.get_ref()) => {
                let message = format!("unknown host `{}`; the file's hosts: {}", h.get_ref(), known());
                return Err(field(h.span(), format!("process[{i}].host"), message));
            }
            (None, false) => {
                let message =
                    format!("no `host`: with `[host.NAME]` tables every process names one ({})", known());
                return Err(field(raw_p.name.span(), format!("process[{i}]"), message));
            }
            _ => {}
        }
        if !hosts.is_empty() && p.name.starts_with("bridge-") {
            let message = format!("`{}`: names `bridge-HOST` are the hosts' bridges'", p.name);
            return Err(field(raw_p.name.span(), format!("process[{i}].name"), message));
        }
    }
    for topic in Topic::ALL {
        let mut on: Vec<&str> = processes
            .iter()
            .filter(|p| p.publishes.contains(&topic))
            .filter_map(|p| p.host.as_deref())
            .collect();
        on.sort_unstable();
        on.dedup();
        if on.len() > 1 {
            let message = format!(
                "`{}` is published on hosts {}; a bridged topic has its publishers on one host",
                topic_name(topic),
                on.join(" and ")
            );
            return Err(field(0..0, "process".into(), message));
        }
    }
    if processes.len() + hosts.len() > bus::MAX_PROCESSES {
        let message = format!(
            "{} processes and {} bridges: a launch file runs at most {} in all",
            processes.len(),
            hosts.len(),
            bus::MAX_PROCESSES
        );
        return Err(field(0..0, "process".into(), message));
    }
    Ok(hosts)
}

/// The topics one host exchanges with the others.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Crossings {
    /// Published on this host, subscribed on another.
    pub send: Vec<Topic>,
    /// Subscribed on this host, published on another.
    pub receive: Vec<Topic>,
}

impl Config {
    pub fn host(&self, name: &str) -> Option<&HostSpec> {
        self.hosts.iter().find(|h| h.name == name)
    }

    /// How the hosts are joined; `None` for a one-host graph.
    pub fn transport(&self) -> Option<Transport> {
        let first = self.hosts.iter().flat_map(|h| h.listen.iter().chain(&h.connect)).next()?;
        Some(if first.starts_with("tcp/") { Transport::LoopbackTcp } else { Transport::Tls })
    }

    /// The graph with each host's certificate files given by `files_of(host)` where the launch
    /// file names none (the launcher's `--certs DIR`, laid out as `reorient certs` writes it).
    pub fn with_certificates(mut self, files_of: impl Fn(&str) -> HostCertificates) -> Config {
        for h in self.hosts.iter_mut().filter(|h| h.certificates.is_none()) {
            h.certificates = Some(files_of(&h.name));
        }
        self
    }

    /// The hosts' names, for messages.
    pub fn host_names(&self) -> String {
        self.hosts.iter().map(|h| h.name.as_str()).collect::<Vec<_>>().join(", ")
    }

    /// What host `host` sends to and receives from the other hosts, in `Topic::ALL` order.
    pub fn crossings(&self, host: &str) -> Crossings {
        let here = |p: &&ProcessSpec| p.host.as_deref() == Some(host);
        let there = |p: &&ProcessSpec| p.host.as_deref().is_some_and(|h| h != host);
        let mut c = Crossings::default();
        for topic in Topic::ALL {
            let published_here = self.processes.iter().filter(here).any(|p| p.publishes.contains(&topic));
            let published_there = self.processes.iter().filter(there).any(|p| p.publishes.contains(&topic));
            let read_here = self.processes.iter().filter(here).any(|p| p.subscribes.contains(&topic));
            let read_there = self.processes.iter().filter(there).any(|p| p.subscribes.contains(&topic));
            if published_here && read_there {
                c.send.push(topic);
            }
            if published_there && read_here {
                c.receive.push(topic);
            }
        }
        c
    }

    /// The host whose process ends the run.
    pub fn ending_host(&self) -> Option<&str> {
        self.processes.iter().find(|p| p.ends_run).and_then(|p| p.host.as_deref())
    }

    /// The graph with each host's bridge appended (after the file's processes, in host-name
    /// order, so every host's launcher gives the same lifecycle indices) and every process
    /// started after its host's bridge. A bridge forwards its host's crossings and the lifecycle
    /// signals of its processes; it is required (the run fails when a host drops out), and on a
    /// host without the run's ending process it ends the run there once the other hosts have
    /// left. A file without hosts is returned as it is.
    pub fn with_bridges(&self) -> Config {
        let mut config = self.clone();
        for p in &mut config.processes {
            if let Some(h) = &p.host {
                p.after.insert(0, bridge_name(h));
            }
        }
        for host in &self.hosts {
            let crossings = self.crossings(&host.name);
            let mut args = vec!["--run".to_string(), "{run}".into(), "--host".into(), host.name.clone()];
            let pairs = |flag: &'static str, values: Vec<String>| {
                values.into_iter().flat_map(move |v| [flag.to_string(), v])
            };
            args.extend(pairs("--listen", host.listen.clone()));
            args.extend(pairs("--connect", host.connect.clone()));
            args.extend(pairs("--send", crossings.send.iter().map(|t| topic_name(*t).to_string()).collect()));
            args.extend(pairs(
                "--receive",
                crossings.receive.iter().map(|t| topic_name(*t).to_string()).collect(),
            ));
            let local =
                self.processes.iter().enumerate().filter(|(_, p)| p.host.as_ref() == Some(&host.name));
            args.extend(pairs("--relay", local.map(|(i, _)| i.to_string()).collect()));
            let peers = self.hosts.iter().filter(|h| h.name != host.name);
            let grant = |h: &HostSpec| {
                let c = self.crossings(&h.name);
                let names = |ts: &[Topic]| ts.iter().map(|t| topic_name(*t)).collect::<Vec<_>>().join(",");
                format!("{}:{}:{}", h.name, names(&c.send), names(&c.receive))
            };
            args.extend(pairs("--peer", peers.map(grant).collect()));
            if self.transport() == Some(Transport::Tls)
                && let Some(c) = &host.certificates
            {
                for (flag, file) in
                    [("--tls-ca", &c.ca), ("--tls-certificate", &c.certificate), ("--tls-key", &c.key)]
                {
                    args.extend([flag.to_string(), file.display().to_string()]);
                }
            }
            let ends_elsewhere = self.ending_host() != Some(host.name.as_str());
            if ends_elsewhere {
                args.push("--end-with-peers".into());
            }
            config.processes.push(ProcessSpec {
                name: bridge_name(&host.name),
                command: BRIDGE_COMMAND.into(),
                args,
                subscribes: crossings.send,
                publishes: crossings.receive,
                after: Vec::new(),
                restart: Restart::Never,
                required: true,
                ends_run: ends_elsewhere,
                env: BTreeMap::new(),
                shutdown_timeout_ms: None,
                host: Some(host.name.clone()),
            });
        }
        config
    }
}

/// The dotted path (`process[2].restart.max_restarts`) of the innermost key or value whose
/// source span contains the start of `span`. Table headers span only the header, so the
/// search looks at every key and value rather than descending by containment.
fn path_at(table: &DeTable, span: &Range<usize>) -> Option<String> {
    fn walk(value: &Spanned<DeValue>, path: String, span: &Range<usize>, best: &mut Option<(usize, String)>) {
        let s = value.span();
        if s.contains(&span.start) && best.as_ref().is_none_or(|(len, _)| s.len() <= *len) {
            *best = Some((s.len(), path.clone()));
        }
        match value.get_ref() {
            DeValue::Table(t) => walk_table(t, &path, span, best),
            DeValue::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    walk(v, format!("{path}[{i}]"), span, best);
                }
            }
            _ => {}
        }
    }
    fn walk_table(t: &DeTable, prefix: &str, span: &Range<usize>, best: &mut Option<(usize, String)>) {
        for (k, v) in t.iter() {
            let path =
                if prefix.is_empty() { k.get_ref().to_string() } else { format!("{prefix}.{}", k.get_ref()) };
            let ks = k.span();
            if ks.contains(&span.start) && best.as_ref().is_none_or(|(len, _)| ks.len() <= *len) {
                *best = Some((ks.len(), path.clone()));
            }
            walk(v, path, span, best);
        }
    }
    let mut best = None;
    walk_table(table, "", span, &mut best);
    best.map(|(_, path)| path)
}
