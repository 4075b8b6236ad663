//! A child for the supervisor tests that speaks the lifecycle protocol. Flags:
//! `--ready-after-ms N` (delay before Ready), `--no-ready`, `--say TEXT` (a line to stdout and
//! one to stderr), `--exit-after-ms N` (then exit with `--code C`, default 0), `--crash`
//! (SIGKILL itself instead of exiting), `--ignore-term` (ignore SIGTERM). Without
//! `--exit-after-ms` it runs until SIGTERM/SIGINT and exits 0.

use std::time::{Duration, Instant};

use bus::{Domain, Lifecycle, LifecycleListener, ProcessEnv, Waiter, Wake};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let has = |flag: &str| args.iter().any(|a| a == flag);
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1));
    let ms = |flag: &str| -> Result<Option<u64>, String> {
        value(flag).map(|v| v.parse().map_err(|_| format!("{flag} {v:?}: not a number"))).transpose()
    };
    let env = ProcessEnv::from_env()?;
    let domain = Domain::new(&env.run)?;
    let node = domain.node(&env.name)?;
    let lifecycle = Lifecycle::new(&domain, &node, env.index)?;
    // Something to wait on, so that SIGTERM arrives through the WaitSet as in real processes.
    let listener = LifecycleListener::new(&domain, &node)?;
    let waiter = Waiter::new(&domain)?;
    let _attached = waiter.attach(&listener)?;
    if has("--ignore-term") {
        // SAFETY: replaces the SIGTERM disposition with "ignore"; no handler code runs.
        unsafe { libc::signal(libc::SIGTERM, libc::SIG_IGN) };
    }
    std::thread::sleep(Duration::from_millis(ms("--ready-after-ms")?.unwrap_or(0)));
    if let Some(text) = value("--say") {
        println!("{text}");
        eprintln!("{text} (stderr)");
    }
    if !has("--no-ready") {
        lifecycle.ready()?;
    }
    let end = ms("--exit-after-ms")?.map(|ms| Instant::now() + Duration::from_millis(ms));
    loop {
        let left = end.map_or(Duration::from_secs(3600), |e| e.saturating_duration_since(Instant::now()));
        if end.is_some() && left.is_zero() {
            break;
        }
        if waiter.wait(left)? == Wake::Terminate && !has("--ignore-term") {
            return Ok(());
        }
    }
    if has("--crash") {
        // SAFETY: signals this very process; nothing runs after it.
        unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
    }
    let code: i32 = value("--code").map_or(Ok(0), |c| c.parse()).map_err(|_| "--code: not a number")?;
    std::process::exit(code);
}
