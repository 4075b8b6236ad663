//! bridge: this host's share of a graph across hosts, over Zenoh (`bridge::Bridge`). Started
//! first on each host by `reorient launch FILE --host NAME`, with arguments the launcher derives
//! from the launch file's hosts: it reports ready once every other host's bridge is there, so
//! no process of this host publishes before the messages can cross; it ends at SIGTERM, or,
//! with `--end-with-peers` (the hosts without the run's ending process), once the other hosts'
//! bridges are gone, and prints what it forwarded.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use bridge::{Bridge, BridgeSpec};
use clap::Parser;
use graph::Process;
use msgs::Topic;

#[derive(Parser)]
#[command(about = "The bridge process of a multi-host graph (started by `reorient launch --host`)")]
struct Args {
    /// The run's name, shared by every host (the Zenoh keys' prefix).
    #[arg(long)]
    run: String,
    /// This host.
    #[arg(long)]
    host: String,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint of another host to connect to (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// A topic to send to the other hosts (repeatable).
    #[arg(long)]
    send: Vec<String>,
    /// A topic to receive from the other hosts (repeatable).
    #[arg(long)]
    receive: Vec<String>,
    /// Lifecycle index of a process of this host, whose signals the other hosts get (repeatable).
    #[arg(long)]
    relay: Vec<usize>,
    /// Another host of the run (repeatable).
    #[arg(long)]
    peer: Vec<String>,
    /// End (exit 0) once every other host's bridge has left, instead of at SIGTERM only.
    #[arg(long)]
    end_with_peers: bool,
    /// How long to wait for the other hosts, ms [default: the launcher's startup timeout].
    #[arg(long, env = "REORIENT_STARTUP_TIMEOUT_MS", default_value_t = 60_000)]
    connect_timeout_ms: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("bridge", || run(&args))
}

fn topics(names: &[String], flag: &str) -> anyhow::Result<Vec<Topic>> {
    names
        .iter()
        .map(|n| {
            Topic::by_name(n).with_context(|| {
                let known: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
                format!("--{flag} {n}: no such topic; known: {}", known.join(", "))
            })
        })
        .collect()
}

fn run(args: &Args) -> anyhow::Result<()> {
    let process = Process::from_env()?;
    let spec = BridgeSpec {
        run: args.run.clone(),
        host: args.host.clone(),
        domain: process.env.run.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        send: topics(&args.send, "send")?,
        receive: topics(&args.receive, "receive")?,
        relay: args.relay.clone(),
        peers: args.peer.clone(),
        sizes: graph::sizes,
    };
    let mut bridge = Bridge::open(spec)?;
    // Within the launcher's own start-up deadline, so that the error says which host is missing.
    let wait = Duration::from_millis(args.connect_timeout_ms.saturating_sub(2_000).max(1_000));
    if !bridge.connect(wait)? {
        return Ok(());
    }
    process.ready()?;
    eprintln!("bridge {}: joined {}", args.host, args.peer.join(", "));
    let traffic = bridge.run(args.end_with_peers)?;
    eprintln!("bridge {}: {traffic}", args.host);
    Ok(())
}
