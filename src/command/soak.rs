//! `reorient soak`: the chaos soak. Runs the launch file's graph again and again (one run per
//! schedule seed), every core kept busy, and while each runs injects a seeded schedule of
//! faults (`launch::chaos::Schedule`) into its processes: SIGKILLs of those the launcher
//! restarts, SIGSTOP / SIGCONT pauses of every one, the recorder, the world, camera-replay and
//! (across hosts) the bridges included; the first fault of every run pauses the recorder (a
//! bridge, across hosts). After each run it holds the launcher's account against
//! what a run guarantees (`launch::chaos::Account::problems`), counts the recording's messages
//! against the launcher's count of what was published, and replays the run with `--verify`;
//! then a table per run and the totals. Exits 1 if any guarantee broke.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::Context;
use launch::chaos::{Account, Action, Fault, Line, Schedule};

use crate::cli::SoakArgs;

/// The processes a soak SIGKILLs: those the launcher restarts (`restart = on-failure`).
const KILLED: [&str; 5] = ["perception", "grasp", "sampler", "executor", "world"];
/// The processes a soak pauses: every one of the graph (bridges only where the file has hosts).
const PAUSED: [&str; 9] = [
    "recorder",
    "world",
    "executor",
    "sampler",
    "grasp",
    "perception",
    "camera-replay",
    "bridge-arm",
    "bridge-gpu",
];

/// How long the first fault of a run (a pause of the recorder, or of a bridge across hosts)
/// waits for the first episode's account, ms after the launch, before it comes anyway.
const FIRST_PAUSE_LATEST_MS: u64 = 60_000;

/// One run of the soak, as it went.
struct Run {
    seed: u64,
    account: Account,
    kills: BTreeMap<String, u32>,
    pauses: BTreeMap<String, u32>,
    recorded: Option<usize>,
    replay: String,
    problems: Vec<String>,
    stopped_early: bool,
}

/// Busy loops on every core, for as long as it lives.
struct Load(Vec<Child>);

impl Load {
    fn start() -> anyhow::Result<Load> {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let spin = || Command::new("sh").args(["-c", "while :; do :; done"]).spawn();
        Ok(Load((0..cores).map(|_| spin()).collect::<Result<_, _>>().context("starting the load")?))
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn signal(pid: i32, sig: libc::c_int) -> bool {
    // SAFETY: kill(2) with a pid the launcher reported for one of its children.
    unsafe { libc::kill(pid, sig) == 0 }
}

/// Every line of the child's stdout and stderr, as they come; the channel ends with both.
fn lines_of(child: &mut Child) -> anyhow::Result<Receiver<String>> {
    let (tx, rx) = std::sync::mpsc::channel();
    let stdout: Box<dyn Read + Send> = Box::new(child.stdout.take().context("no stdout")?);
    let stderr: Box<dyn Read + Send> = Box::new(child.stderr.take().context("no stderr")?);
    for stream in [stdout, stderr] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
    }
    Ok(rx)
}

/// One run of the graph under the schedule of `seed`.
fn soak_one(args: &SoakArgs, exe: &Path, seed: u64, file: &Path, bridges: &[String]) -> anyhow::Result<Run> {
    let run_name = format!("soak{seed}-{}", std::process::id() % 100_000);
    let mut child = Command::new(exe)
        .arg("launch")
        .arg(&args.file)
        .args(["--episodes", &args.episodes.to_string(), "--run", &run_name, "--record"])
        .arg(file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting reorient launch")?;
    let lines = lines_of(&mut child)?;
    let mut schedule = Schedule::new(seed, &KILLED, &PAUSED);
    let mut account = Account::default();
    let mut pids: BTreeMap<String, i32> = BTreeMap::new();
    let (mut kills, mut pauses) = (BTreeMap::new(), BTreeMap::new());
    let mut paused: Vec<(i32, Instant)> = Vec::new();
    // The first fault of every run pauses the recorder (across hosts, a bridge), so that every
    // run holds it to its guarantees too; the rest are drawn. It comes once the first episode
    // is accounted for: the graph is up and the rest of the run to come, however fast the
    // machine (a fixed delay fell after the last episode of a release build's short run).
    let first = bridges.first().cloned().unwrap_or_else(|| "recorder".into());
    let mut next =
        Action { after_ms: FIRST_PAUSE_LATEST_MS, target: first, fault: Fault::Pause { ms: 1_000 } };
    let mut due = Instant::now() + Duration::from_millis(next.after_ms);
    let mut first_pending = true;
    let mut stopped_early = false;
    let mut log = Vec::new();
    loop {
        let wait = due
            .min(paused.iter().map(|p| p.1).min().unwrap_or(due))
            .saturating_duration_since(Instant::now());
        match lines.recv_timeout(wait) {
            Ok(line) => {
                if args.verbose {
                    println!("{line}");
                }
                if line.contains("failed for good") {
                    stopped_early = true;
                }
                match account.read(&line) {
                    Some(Line::Started { name, pid }) => {
                        pids.insert(name, pid);
                    }
                    Some(Line::Episode { .. }) if first_pending => due = Instant::now(),
                    _ => {}
                }
                log.push(line);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        let now = Instant::now();
        paused.retain(|&(pid, until)| {
            if until <= now {
                signal(pid, libc::SIGCONT);
                false
            } else {
                true
            }
        });
        if now >= due {
            // A target not (yet) started, or gone, is passed over: the schedule moves on.
            if let Some(&pid) = pids.get(&next.target) {
                match next.fault {
                    Fault::Kill => {
                        if signal(pid, libc::SIGKILL) {
                            *kills.entry(next.target.clone()).or_insert(0) += 1;
                            log.push(format!("soak: SIGKILL {} (pid {pid})", next.target));
                        }
                    }
                    Fault::Pause { ms } => {
                        if signal(pid, libc::SIGSTOP) {
                            *pauses.entry(next.target.clone()).or_insert(0) += 1;
                            paused.push((pid, now + Duration::from_millis(ms)));
                            log.push(format!("soak: SIGSTOP {} (pid {pid}) for {ms} ms", next.target));
                        }
                    }
                }
            }
            first_pending = false;
            next = schedule.next_action();
            due = now + Duration::from_millis(next.after_ms);
        }
    }
    for (pid, _) in paused {
        signal(pid, libc::SIGCONT);
    }
    let status = child.wait().context("waiting for reorient launch")?;
    let mut problems = account.problems(args.episodes as u64);
    if stopped_early {
        // A process whose restarts ran out stops the run: the episodes it never started are
        // not owed an account.
        problems.retain(|p| !p.ends_with("was never accounted for"));
    } else if !status.success() {
        problems.push(format!("reorient launch exited {status}"));
    }
    let recorded = match record::read(file) {
        Ok(r) => {
            if r.truncated {
                problems.push("the recording is truncated".into());
            }
            Some(r.messages.len())
        }
        Err(e) => {
            problems.push(format!("the recording does not read: {e}"));
            None
        }
    };
    if let (Some(published), Some(recorded)) = (account.published, recorded)
        && published != recorded as u64
    {
        problems
            .push(format!("the launcher counted {published} messages published, the file holds {recorded}"));
    }
    let replay = if account.finished() == 0 {
        "no finished episode".to_string()
    } else {
        let out =
            Command::new(exe).args(["replay", "--verify"]).arg(file).output().context("running replay")?;
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        if out.status.success() && text.contains("every message identical") {
            "identical".to_string()
        } else {
            problems.push(format!("replay --verify: {}", text.lines().last().unwrap_or_default()));
            "differs".to_string()
        }
    };
    if !problems.is_empty() && !args.verbose {
        eprintln!("soak: seed {seed}: the launcher's output:\n{}", log.join("\n"));
    }
    Ok(Run { seed, account, kills, pauses, recorded, replay, problems, stopped_early })
}

pub fn run(args: &SoakArgs) -> anyhow::Result<()> {
    if args.seeds == 0 || args.episodes == 0 {
        anyhow::bail!(
            "--seeds {} --episodes {}: a soak needs at least one of each",
            args.seeds,
            args.episodes
        );
    }
    let exe = std::env::current_exe().context("finding this executable")?;
    let kept;
    let dir: PathBuf = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("--out {}", d.display()))?;
            d.clone()
        }
        None => {
            kept = tempfile::tempdir().context("a directory for the soak's recordings")?;
            kept.path().to_path_buf()
        }
    };
    let config = launch::Config::load(&args.file)?;
    let bridges: Vec<String> = config.hosts.iter().map(|h| launch::bridge_name(&h.name)).collect();
    let _load = if args.no_load { None } else { Some(Load::start()?) };
    let bar = indicatif::ProgressBar::new(args.seeds);
    let mut runs = Vec::new();
    for seed in args.seed_base..args.seed_base + args.seeds {
        let file = dir.join(format!("soak-{seed}.mcap"));
        runs.push(soak_one(args, &exe, seed, &file, &bridges)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "| seed | episodes | finished | interrupted | kills | pauses | restarts | published | recorded | lost | told twice | replay --verify |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut total = BTreeMap::<&str, u64>::new();
    let mut kills_by = BTreeMap::<String, u32>::new();
    let mut pauses_by = BTreeMap::<String, u32>::new();
    for r in &runs {
        let kills: u32 = r.kills.values().sum();
        let restarts: u32 = r.account.restarts().values().sum();
        let twice = r.account.episodes.values().filter(|a| a.len() > 1).count();
        let lost = match (r.account.published, r.recorded) {
            (Some(p), Some(n)) => p.saturating_sub(n as u64).to_string(),
            _ => "?".into(),
        };
        let list = |m: &BTreeMap<String, u32>| {
            m.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
        };
        let pauses: u32 = r.pauses.values().sum();
        println!(
            "| {} | {} | {} | {} | {kills} ({}) | {pauses} ({}) | {restarts} | {} | {} | {lost} | {twice} | {}{} |",
            r.seed,
            r.account.episodes.len(),
            r.account.finished(),
            r.account.interrupted(),
            list(&r.kills),
            list(&r.pauses),
            r.account.published.map_or("?".into(), |p| p.to_string()),
            r.recorded.map_or("?".into(), |n| n.to_string()),
            r.replay,
            if r.stopped_early { ", stopped: restarts used up" } else { "" },
        );
        for (k, n) in &r.kills {
            *kills_by.entry(k.clone()).or_default() += n;
        }
        for (k, n) in &r.pauses {
            *pauses_by.entry(k.clone()).or_default() += n;
        }
        *total.entry("interrupted").or_default() += r.account.interrupted() as u64;
        *total.entry("episodes").or_default() += r.account.episodes.len() as u64;
        *total.entry("kills").or_default() += u64::from(kills);
        *total.entry("pauses").or_default() += u64::from(pauses);
        *total.entry("restarts").or_default() += u64::from(restarts);
        *total.entry("twice").or_default() += twice as u64;
        if let (Some(p), Some(n)) = (r.account.published, r.recorded) {
            *total.entry("lost").or_default() += p.saturating_sub(n as u64);
        }
    }
    let by =
        |m: &BTreeMap<String, u32>| m.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ");
    let n = |k: &str| total.get(k).copied().unwrap_or(0);
    println!(
        "soak: {} runs, {} episodes ({} interrupted), {} kills ({}), {} pauses ({}), {} restarts; {} messages lost, \
         {} episodes told twice",
        runs.len(),
        n("episodes"),
        n("interrupted"),
        n("kills"),
        by(&kills_by),
        n("pauses"),
        by(&pauses_by),
        n("restarts"),
        n("lost"),
        n("twice"),
    );
    let problems: Vec<String> =
        runs.iter().flat_map(|r| r.problems.iter().map(move |p| format!("seed {}: {p}", r.seed))).collect();
    if !problems.is_empty() {
        anyhow::bail!("the soak broke {} guarantee(s):\n  {}", problems.len(), problems.join("\n  "));
    }
    println!("soak: every guarantee held");
    Ok(())
}
