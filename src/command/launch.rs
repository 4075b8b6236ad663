//! `reorient launch`: runs the process graph of a launch file until its scene set is done,
//! prints one line per episode and a summary (success, latency against the budget, restarts,
//! the recording's per-topic counts), and exits non-zero when a process failed for good.
//!
//! The launcher watches the graph through its own subscriber node (scene truths for episode
//! starts; stage headers for the per-stage split; outcomes), so it can say which episodes a
//! restart interrupted: those started and never answered.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use graph::Process;
pub use launch::watch::{EpisodeReport, Published, RecordingCheck, RunReport};
use launch::watch::{Watch, episode_line};
use launch::{Config, Event, Supervisor, Vars};
use msgs::Topic;

use crate::cli::LaunchArgs;

/// Options of one launched run.
pub struct RunOptions {
    pub episodes: usize,
    pub record: Option<PathBuf>,
    pub planner: String,
    /// What the robot knows, for `{regime}`.
    pub regime: episode::Regime,
    /// The world, for `{world}`.
    pub world: world::Realism,
    /// The scene set for `{scenes}` (absolute).
    pub scenes: PathBuf,
    /// Leave camera-replay out: the graph waits for `reorient play` until interrupted.
    pub no_camera: bool,
    /// Print every process's log lines (prefixed) and one line per episode.
    pub verbose: bool,
    /// Advanced once per finished or interrupted episode.
    pub progress: Option<indicatif::ProgressBar>,
    /// The host to run, in a launch file with hosts.
    pub host: Option<String>,
    /// The run's name [default: [`new_run_name`]]; every host's launcher is given the same.
    pub run: Option<String>,
    /// Serve the graph's Foxglove views live on this host:port (the `live` process).
    pub live: Option<String>,
    /// In a launch file with hosts, the host the live view runs on [default: the recorder's,
    /// else the ending process's]; every host's launcher must be given the same.
    pub live_host: Option<String>,
}

/// The process that publishes frames and whose end ends the run.
pub const CAMERA: &str = "camera-replay";
/// The process that records the run.
pub const RECORDER: &str = "recorder";

/// A domain name for a new run: unique on this machine (pid and clock).
pub fn new_run_name() -> String {
    format!("r{}-{}", std::process::id(), pipeline::clock::now_ns() % 1_000_000_000)
}

/// Launches `config`'s graph for one run: the graph as asked for, started and watched until
/// camera-replay is done (or Ctrl-C), then stopped producers first.
pub fn run_graph(config: Config, opts: &RunOptions) -> anyhow::Result<RunReport> {
    let run = opts.run.clone().unwrap_or_else(new_run_name);
    let domain = launch::domain_name(&run, opts.host.as_deref());
    // The episodes are watched where they end: on the host of the run's ending process.
    let watches_episodes = opts.host.is_none() || config.ending_host() == opts.host.as_deref();
    let budget_ms = config.run.budget_ms;
    let vars = Vars {
        run: run.clone(),
        host: opts.host.clone().unwrap_or_default(),
        record: opts.record.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
        episodes: opts.episodes.to_string(),
        planner: opts.planner.clone(),
        regime: opts.regime.name().to_string(),
        scenes: opts.scenes.display().to_string(),
        budget_ms: budget_ms.to_string(),
        world: opts.world.name().to_string(),
    };
    let config = graph_as_asked(config, opts)?;
    let process_count = config.processes.len();
    let mut sup = Supervisor::new(config, vars, log_sink(opts.verbose))?;
    let observer = Process::standalone(&domain, "launcher-watch")?;
    if opts.verbose {
        let recording = opts
            .record
            .as_ref()
            .map_or("not recorded".to_string(), |p| format!("recording to {}", p.display()));
        let host = opts.host.as_ref().map_or(String::new(), |h| format!(" host {h},"));
        println!(
            "launch: run {run} ({process_count} processes,{host} planner {}, {} regime, {} world, {recording})",
            opts.planner, opts.regime, opts.world
        );
    }
    if opts.no_camera {
        println!("launch: run {run} waits for frames: reorient play FILE --run {run}  (Ctrl-C ends it)");
    }
    let mut watch = Watch::new(&observer)?;
    let mut eps: BTreeMap<u64, EpisodeReport> = BTreeMap::new();
    let (restarts, blames) = watch_until_done(&mut sup, &mut watch, &mut eps, opts, budget_ms)?;
    let report = sup.shutdown()?;
    let mut accounted = watch.drain(&mut eps)?;
    accounted.extend(account_passed(&mut eps, &blames, true));
    accounted.sort_unstable();
    accounted.dedup();
    for e in accounted {
        if opts.verbose && watches_episodes {
            println!("{}", episode_line(&eps[&e], budget_ms));
        }
        if let Some(bar) = &opts.progress {
            bar.inc(1);
        }
    }
    for (name, ending) in &report.processes {
        let here = !matches!(ending, launch::Ending::OtherHost);
        if here
            && (!matches!(ending, launch::Ending::Terminated(_) | launch::Ending::Exited(_)) || opts.verbose)
        {
            println!("launch: {name}: {}", ending.describe());
        }
    }
    if !watches_episodes {
        eps.clear();
    }
    let published = watch.published();
    drop(watch);
    drop(observer);
    // Every node is gone now; what iceoryx2 files of this run remain would be stale.
    let leftovers = bus::Domain::new(&domain)?.leftovers();
    Ok(RunReport {
        run,
        host: opts.host.clone(),
        watches_episodes,
        episodes: eps.into_values().collect(),
        record: opts.record.clone(),
        failed: report.failed,
        restarts,
        budget_ms,
        leftovers,
        published,
    })
}

/// The launch file's graph as this run asks for it: without the recorder when nothing is
/// recorded, without camera-replay for `--no-camera`, lossless channels only for
/// `[record] foxglove = false`.
fn graph_as_asked(mut config: Config, opts: &RunOptions) -> anyhow::Result<Config> {
    // First, while the recorder whose host it defaults to is still in the graph.
    if let Some(addr) = &opts.live {
        config = with_live(config, addr, opts.live_host.as_deref())?;
    } else if let Some(host) = &opts.live_host {
        anyhow::bail!("--live-host {host}: without --live there is no live view to place");
    }
    if opts.record.is_none() && config.processes.iter().any(|p| p.name == RECORDER) {
        config = without_process(config, RECORDER)?;
    }
    if opts.no_camera {
        config = without_process(config, CAMERA)?;
    }
    if !config.record.foxglove {
        for p in config.processes.iter_mut().filter(|p| p.name == RECORDER) {
            p.args.push("--no-foxglove".into());
        }
    }
    Ok(config)
}

/// The process serving the graph's Foxglove views for `--live`.
pub const LIVE: &str = "live";

/// `config` with the live view appended: it reads every topic, starts after the recorder (if
/// any) and before camera-replay (so it listens before the first frame), is never restarted
/// and is not required (it only watches). In a launch file with hosts it runs on `host` (by
/// default the recorder's, else the ending process's), and the bridges bring it the topics
/// published elsewhere, as they would any subscriber's; every host's launcher appends it alike,
/// so that all of them number the processes the same.
fn with_live(mut config: Config, addr: &str, host: Option<&str>) -> anyhow::Result<Config> {
    if config.processes.iter().any(|p| p.name == LIVE) {
        anyhow::bail!("--live: the launch file already has a process named {LIVE:?}");
    }
    let host = match (config.hosts.is_empty(), host) {
        (true, None) => None,
        (true, Some(h)) => anyhow::bail!("--live-host {h}: the launch file has no hosts"),
        (false, given) => {
            let default = || {
                let recorder =
                    config.processes.iter().find(|p| p.name == RECORDER).and_then(|p| p.host.as_deref());
                recorder.or(config.ending_host()).map(str::to_string)
            };
            let chosen = given.map(str::to_string).or_else(default);
            let chosen = chosen.context("--live: name the host to serve it on with --live-host")?;
            if config.host(&chosen).is_none() {
                anyhow::bail!(
                    "--live-host {chosen}: not a host of the launch file ({})",
                    config.host_names()
                );
            }
            Some(chosen)
        }
    };
    if config.processes.len() >= bus::MAX_PROCESSES {
        anyhow::bail!("--live: the graph already has {} processes, the most a run holds", bus::MAX_PROCESSES);
    }
    if let Some((host, _)) = addr.rsplit_once(':')
        && !launch::is_loopback(host)
    {
        eprintln!(
            "launch: warning: --live {addr}: not a loopback address: anyone who can reach it may watch \
             this graph's camera, plans and outcomes, unauthenticated"
        );
    }
    let after = config.processes.iter().filter(|p| p.name == RECORDER).map(|p| p.name.clone()).collect();
    config.processes.push(launch::ProcessSpec {
        name: LIVE.into(),
        command: "reorient-live".into(),
        args: vec!["--bind".into(), addr.into()],
        subscribes: Topic::ALL.to_vec(),
        publishes: Vec::new(),
        after,
        restart: launch::Restart::Never,
        required: false,
        ends_run: false,
        env: BTreeMap::new(),
        shutdown_timeout_ms: None,
        host,
    });
    for p in config.processes.iter_mut().filter(|p| p.name == CAMERA) {
        p.after.push(LIVE.into());
    }
    Ok(config)
}

/// Where the processes' log lines go: all of them, prefixed, or (quiet runs such as bench) only
/// the lines that say something went wrong.
fn log_sink(verbose: bool) -> launch::LogSink {
    if verbose {
        return launch::stdout_sink();
    }
    std::sync::Arc::new(|line: launch::LogLine| {
        if line.stderr && (line.text.contains("error") || line.text.contains("panicked")) {
            eprintln!("{line}");
        }
    })
}

/// A restart or a failure for good, not yet blamed for an episode: the newest episode the run
/// had begun when it happened, and what to say.
struct Blame {
    newest: u64,
    why: String,
}

/// The blame for episode `e`, left without an outcome: the latest restart or failure that came
/// while it or the episode before it ran. A process restarted as one episode ends is announced
/// to camera-replay only once the next has begun, and camera-replay gives up that one.
fn blame_for(e: u64, blames: &[Blame]) -> Option<&str> {
    blames.iter().rev().find(|b| b.newest + 1 >= e && b.newest <= e).map(|b| b.why.as_str())
}

/// Accounts the episodes the run has moved past (a later episode has begun) without an
/// outcome, and those whose outcome is the world's refusal while a restart is blamed for them
/// (a restarted world held no scene for them): interrupted, with the process to blame. With
/// `all`, every episode still without an account (the run is over). Returns those accounted.
fn account_passed(eps: &mut BTreeMap<u64, EpisodeReport>, blames: &[Blame], all: bool) -> Vec<u64> {
    let newest = eps.keys().max().copied().unwrap_or(0);
    let mut accounted = Vec::new();
    for r in eps.values_mut() {
        let refused = r.outcome.is_some_and(|o| o.failure.lossy() == ::episode::Failure::WorldRefused.name());
        if refused && let Some(why) = blame_for(r.episode, blames) {
            // Printed already as its outcome when it came: say it again as what it was.
            r.late_outcome = r.outcome.take();
            r.interrupted = Some(format!("interrupted: {why}"));
            accounted.push(r.episode);
            continue;
        }
        if r.outcome.is_some() || r.interrupted.is_some() || !(all || r.episode < newest) {
            continue;
        }
        let why = match blame_for(r.episode, blames) {
            Some(why) => why,
            None if all => "no outcome before the run ended",
            None => "no outcome before camera-replay moved on (its episode timeout)",
        };
        r.account_interrupted(why);
        accounted.push(r.episode);
    }
    accounted
}

/// Polls the supervisor and the watch until the run ends (or Ctrl-C): prints each episode's
/// account once it has one (its outcome, or interrupted with the process to blame once the run
/// has moved past it); returns the restarts.
fn watch_until_done(
    sup: &mut Supervisor,
    watch: &mut Watch,
    eps: &mut BTreeMap<u64, EpisodeReport>,
    opts: &RunOptions,
    budget_ms: u64,
) -> anyhow::Result<(Vec<String>, Vec<Blame>)> {
    let stop = launch::interrupted();
    let mut restarts = Vec::new();
    let mut blames: Vec<Blame> = Vec::new();
    let done = |eps: &BTreeMap<u64, EpisodeReport>, e: u64| {
        if opts.verbose {
            println!("{}", episode_line(&eps[&e], budget_ms));
        }
        if let Some(bar) = &opts.progress {
            bar.inc(1);
        }
    };
    loop {
        if stop.load(Ordering::Relaxed) {
            println!("launch: interrupted, shutting down");
            return Ok((restarts, blames));
        }
        let events = sup.poll(Duration::from_millis(100))?;
        let mut accounted = watch.drain(eps)?;
        let mut ended = false;
        for ev in events {
            let newest = eps.keys().max().copied().unwrap_or(0);
            match ev {
                Event::Restarting { name, attempt, after_ms } => {
                    let open: Vec<u64> = eps
                        .values()
                        .filter(|r| r.outcome.is_none() && r.interrupted.is_none())
                        .map(|r| r.episode)
                        .collect();
                    restarts.push(format!("{name} (attempt {attempt}, during episodes {open:?})"));
                    blames.push(Blame { newest, why: format!("{name} died and was restarted") });
                    println!("launch: {name} exited, restarting in {after_ms} ms (attempt {attempt})");
                }
                Event::FailedForGood { name, status } => {
                    println!(
                        "launch: {name} failed for good ({status}): its restarts are used up; the run stops"
                    );
                    blames.push(Blame { newest, why: format!("{name} failed for good") });
                }
                Event::Exited { name, status } if !status.success() => {
                    println!("launch: {name} exited ({status})")
                }
                Event::RunEnded => ended = true,
                Event::Started { name, pid } if opts.verbose => {
                    println!("launch: {name} started (pid {pid})")
                }
                Event::Ready { name } if opts.verbose => println!("launch: {name} ready"),
                Event::ReadyElsewhere { name } if opts.verbose => {
                    println!("launch: {name} ready on its host")
                }
                _ => {}
            }
        }
        // After this poll's restarts are known: a refused outcome they explain is printed once,
        // as the interruption it was.
        accounted.extend(account_passed(eps, &blames, false));
        accounted.sort_unstable();
        accounted.dedup();
        for e in accounted {
            done(eps, e);
        }
        if ended {
            return Ok((restarts, blames));
        }
    }
}

/// `config` without process `name` (and without it in anyone's `after`).
pub fn without_process(mut config: Config, name: &str) -> anyhow::Result<Config> {
    config.processes.retain(|p| p.name != name);
    for p in &mut config.processes {
        p.after.retain(|a| a != name);
    }
    Ok(config)
}

/// The record path: `--record`, else the launch file's `[record] path` ({run} filled in),
/// relative paths taken from the current directory; None with `--no-record` or an empty path.
fn record_path(args: &LaunchArgs, config: &Config, run_hint: &str) -> anyhow::Result<Option<PathBuf>> {
    if args.no_record {
        return Ok(None);
    }
    let path = match &args.record {
        Some(p) => p.clone(),
        None if config.record.path.is_empty() => return Ok(None),
        None => config.base_dir.join(config.record.path.replace("{run}", run_hint)),
    };
    let path = std::path::absolute(&path).with_context(|| format!("{}", path.display()))?;
    Ok(Some(path))
}

/// `name` is a planner the graph's sampler process runs (the learned ones).
pub fn graph_planner(name: &str) -> anyhow::Result<()> {
    const GRAPH: &str = "reorientdiff, reorientdiff-noguide, m1m2-grid";
    let in_process = planner::Kind::by_name(name).is_some_and(|k| !k.runs_in_graph());
    if planner::Kind::by_name(name).is_some() && !in_process {
        Ok(())
    } else if in_process || ::episode::PLANNERS.contains(&name) {
        anyhow::bail!(
            "planner {name:?} runs in-process only (reorient episode, reorient eval); the graph's sampler runs {GRAPH}"
        )
    } else {
        anyhow::bail!("unknown planner {name:?}; the graph's sampler runs {GRAPH}")
    }
}

/// The scene set: `given` (from the current directory), else the launch file's `[run] scenes`
/// (from its directory); it must be a readable scene set, checked here so that a bad file is
/// reported before any process starts.
pub fn scenes_path(given: Option<&Path>, config: &Config) -> anyhow::Result<PathBuf> {
    let path = match given {
        Some(p) => p.to_path_buf(),
        None if config.run.scenes.is_empty() => {
            anyhow::bail!("no scene set: give --scenes or `[run] scenes`")
        }
        None => config.base_dir.join(&config.run.scenes),
    };
    let path = std::path::absolute(&path).with_context(|| format!("{}", path.display()))?;
    record::read_scene_set(&path)?;
    Ok(path)
}

pub fn run(args: &LaunchArgs) -> anyhow::Result<()> {
    graph_planner(&args.planner)?;
    let mut config = Config::load(&args.file)?;
    if let Some(dir) = &args.certs {
        config = config.with_certificates(|host| {
            let f = bridge::certs::files_in(dir, host);
            launch::HostCertificates { ca: f.ca, certificate: f.certificate, key: f.key }
        });
    }
    let stamp = format!("{}", std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH)?.as_secs());
    let record = record_path(args, &config, &stamp)?;
    let scenes = scenes_path(args.scenes.as_deref(), &config)?;
    if let Some(run) = &args.run {
        check_run_name(run, &config)?;
    }
    if !config.hosts.is_empty() && args.host.is_none() {
        return run_every_host(args, &config, record.as_deref(), &scenes);
    }
    if let Some(host) = &args.host {
        check_certificates(&config, host)?;
    }
    let ending_host = config.ending_host().unwrap_or("(none)").to_string();
    let recorder_host = config.processes.iter().find(|p| p.name == RECORDER).and_then(|p| p.host.clone());
    let opts = RunOptions {
        episodes: args.episodes,
        record: record.clone(),
        planner: args.planner.clone(),
        regime: args.regime,
        world: args.realism,
        scenes,
        no_camera: args.no_camera,
        verbose: true,
        progress: None,
        host: args.host.clone(),
        run: args.run.clone(),
        live: args.live.clone(),
        live_host: args.live_host.clone(),
    };
    let report = run_graph(config, &opts)?;
    if !report.watches_episodes {
        println!(
            "launch: host {}: run {} over; its episodes are reported on host {}",
            report.host.as_deref().unwrap_or_default(),
            report.run,
            ending_host
        );
        if report.failed {
            anyhow::bail!("a process failed for good (see above)");
        }
        return Ok(());
    }
    print!("{}", launch::watch::summary(&report));
    let recorded_here = report.host.is_none() || recorder_host == report.host;
    if let Some(path) = report.record.as_ref().filter(|_| recorded_here) {
        print_recording(path, &report.published)?;
    }
    if report.failed {
        anyhow::bail!("a process failed for good (see above)");
    }
    Ok(())
}

/// A run name every host's domain can be made of: `<run>-<host>` within iceoryx2's 32 bytes.
fn check_run_name(run: &str, config: &Config) -> anyhow::Result<()> {
    let longest = config.hosts.iter().map(|h| h.name.as_str()).max_by_key(|h| h.len());
    let domain = launch::domain_name(run, longest);
    bus::Domain::new(&domain).with_context(|| format!("--run {run}"))?;
    Ok(())
}

/// Over quic/ or tls/ endpoints, host `host` needs its certificate files, and they must be there.
fn check_certificates(config: &Config, host: &str) -> anyhow::Result<()> {
    if config.transport() != Some(launch::Transport::Tls) {
        return Ok(());
    }
    let spec = config.host(host).with_context(|| format!("--host {host}: not a host of the launch file"))?;
    let Some(c) = &spec.certificates else {
        anyhow::bail!(
            "host {host}: authenticated (quic/, tls/) endpoints need its certificate: name `ca`, `certificate` and `key` in \
             [host.{host}], or pass --certs DIR (made by `reorient certs --hosts {} --out DIR`)",
            config.hosts.iter().map(|h| h.name.as_str()).collect::<Vec<_>>().join(",")
        );
    };
    for (what, file) in [("CA certificate", &c.ca), ("certificate", &c.certificate), ("key", &c.key)] {
        std::fs::metadata(file).with_context(|| format!("host {host}: its {what} {}", file.display()))?;
    }
    Ok(())
}

/// A launch file with hosts and no `--host`: every host on this machine, each by a launcher of
/// its own (`reorient launch FILE --host NAME --run RUN`, as on separate machines), all with
/// the same run name, recording path and scene set; fails when any of them fails. Over quic/ or tls/
/// endpoints, hosts without certificate files get a throw-away CA's, made for this run in a
/// private temporary directory and removed with it.
fn run_every_host(
    args: &LaunchArgs,
    config: &Config,
    record: Option<&Path>,
    scenes: &Path,
) -> anyhow::Result<()> {
    let run = args.run.clone().unwrap_or_else(new_run_name);
    let exe = std::env::current_exe().context("finding this executable")?;
    println!("launch: run {run} on hosts {} (one launcher each)", config.host_names());
    let needs_certs = config.transport() == Some(launch::Transport::Tls)
        && config.hosts.iter().any(|h| h.certificates.is_none());
    if needs_certs && args.certs.is_none() && config.hosts.iter().any(|h| h.certificates.is_some()) {
        // A throw-away CA would not have signed the files the launch file names.
        let without: Vec<&str> =
            config.hosts.iter().filter(|h| h.certificates.is_none()).map(|h| h.name.as_str()).collect();
        anyhow::bail!(
            "hosts {} name no certificate files while others do: name them too, or pass --certs DIR",
            without.join(", ")
        );
    }
    let throwaway = if needs_certs && args.certs.is_none() {
        let mut builder = tempfile::Builder::new();
        builder.prefix("reorient-certs-");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o700));
        }
        let dir = builder.tempdir().context("a private directory for the run's certificates")?;
        let hosts: Vec<&str> = config.hosts.iter().map(|h| h.name.as_str()).collect();
        bridge::certs::Deployment::make(&run, &hosts)?.write(dir.path())?;
        println!(
            "launch: a throw-away CA and certificates for hosts {} (this run only)",
            config.host_names()
        );
        Some(dir)
    } else {
        None
    };
    let certs = throwaway.as_ref().map(|d| d.path()).or(args.certs.as_deref());
    let mut children = Vec::new();
    for host in &config.hosts {
        let mut cmd = std::process::Command::new(&exe);
        cmd.arg("launch").arg(&args.file).args(["--host", &host.name, "--run", &run]);
        if let Some(dir) = certs {
            cmd.arg("--certs").arg(dir);
        }
        cmd.args(["--episodes", &args.episodes.to_string(), "--planner", &args.planner]);
        cmd.args(["--regime", args.regime.name(), "--world", args.realism.name()])
            .arg("--scenes")
            .arg(scenes);
        match record {
            Some(path) => cmd.arg("--record").arg(path),
            None => cmd.arg("--no-record"),
        };
        if args.no_camera {
            cmd.arg("--no-camera");
        }
        if let Some(addr) = &args.live {
            cmd.args(["--live", addr]);
        }
        if let Some(live_host) = &args.live_host {
            cmd.args(["--live-host", live_host]);
        }
        let child = cmd.spawn().with_context(|| format!("starting the launcher of host {}", host.name))?;
        children.push((host.name.clone(), child));
    }
    let mut failed = Vec::new();
    for (host, mut child) in children {
        let status = child.wait().with_context(|| format!("waiting for the launcher of host {host}"))?;
        if !status.success() {
            failed.push(format!("{host} ({status})"));
        }
    }
    if !failed.is_empty() {
        anyhow::bail!("the launcher of host {} failed (see above)", failed.join(", "));
    }
    Ok(())
}

/// Prints the recording's per-topic counts against what was published; an error naming the
/// topics and counts when a published message is missing from it.
fn print_recording(path: &Path, published: &Published) -> anyhow::Result<()> {
    let check = RecordingCheck::of(path, published)?;
    let list: Vec<String> = check
        .topics
        .iter()
        .map(|&(t, _, recorded)| format!("{} {recorded}", launch::topic_name(t)))
        .collect();
    println!("recording: {} ({})", path.display(), list.join(", "));
    let lost: Vec<String> = check
        .topics
        .iter()
        .filter(|&&(_, published, recorded)| recorded < published)
        .map(|&(t, published, recorded)| {
            format!("{} {} of {published}", launch::topic_name(t), published - recorded)
        })
        .collect();
    if check.lost() > 0 {
        let what = format!("the recording lacks {} published messages: {}", check.lost(), lost.join(", "));
        println!("recording: {what}");
        anyhow::bail!(what);
    }
    println!(
        "recording: every published message is in it ({} in all)",
        check.topics.iter().map(|t| t.1).sum::<u64>()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(e: u64) -> EpisodeReport {
        EpisodeReport { episode: e, ..EpisodeReport::default() }
    }

    fn outcome(e: u64, failure: &str) -> msgs::Outcome {
        let mut o = *msgs::zeroed::<msgs::Outcome>();
        o.header.episode = e;
        o.failure = msgs::Text::new("failure", failure).expect("fits");
        o
    }

    #[test]
    fn a_restart_is_blamed_for_the_episode_camera_replay_gave_up_not_the_one_that_finished() {
        // Perception died as episode 4 ended: 4's outcome still came; camera-replay heard of
        // the restart in episode 5 and gave that one up, beginning 6.
        let blames = [Blame { newest: 4, why: "perception died and was restarted".into() }];
        let mut eps: BTreeMap<u64, EpisodeReport> = (1..=6).map(|e| (e, episode(e))).collect();
        for e in 1..=4 {
            assert!(eps.get_mut(&e).expect("episode").account_outcome(outcome(e, "")));
        }
        assert_eq!(account_passed(&mut eps, &blames, false), vec![5]);
        assert_eq!(eps[&5].interrupted.as_deref(), Some("interrupted: perception died and was restarted"));
        assert!(eps[&4].interrupted.is_none() && eps[&4].outcome.is_some());
        // Episode 6 is under way: no account yet; at the end of the run, one, which the
        // restart before it is not to blame for.
        assert!(eps[&6].interrupted.is_none());
        assert_eq!(account_passed(&mut eps, &blames, true), vec![6]);
        assert_eq!(eps[&6].interrupted.as_deref(), Some("interrupted: no outcome before the run ended"));
        // Each once.
        assert!(account_passed(&mut eps, &blames, true).is_empty());
    }

    #[test]
    fn a_restarted_worlds_refusal_is_the_interruption_it_was_and_a_timeout_says_so() {
        let blames = [Blame { newest: 2, why: "world died and was restarted".into() }];
        let mut eps: BTreeMap<u64, EpisodeReport> = (1..=4).map(|e| (e, episode(e))).collect();
        assert!(eps.get_mut(&1).expect("episode").account_outcome(outcome(1, "")));
        assert!(eps.get_mut(&2).expect("episode").account_outcome(outcome(2, "world_refused")));
        assert_eq!(account_passed(&mut eps, &blames, false), vec![2, 3]);
        assert_eq!(eps[&2].interrupted.as_deref(), Some("interrupted: world died and was restarted"));
        assert!(eps[&2].outcome.is_none() && eps[&2].late_outcome.is_some());
        // No restart near episode 3 or 4: 3 was given up on by camera-replay's timeout.
        let none: [Blame; 0] = [];
        let mut later: BTreeMap<u64, EpisodeReport> = (3..=4).map(|e| (e, episode(e))).collect();
        assert_eq!(account_passed(&mut later, &none, false), vec![3]);
        assert!(later[&3].interrupted.as_deref().is_some_and(|w| w.contains("episode timeout")));
        assert_eq!(account_passed(&mut later, &none, true), vec![4]);
        assert_eq!(later[&4].interrupted.as_deref(), Some("interrupted: no outcome before the run ended"));
    }
}
