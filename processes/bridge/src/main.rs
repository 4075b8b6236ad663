//! bridge: this host's share of a graph across hosts, over Zenoh (`bridge::Bridge`). Started
//! first on each host by `reorient launch FILE --host NAME`, with arguments the launcher derives
//! from the launch file's hosts: it reports ready once every other host's bridge is there, so
//! no process of this host publishes before the messages can cross; it ends at SIGTERM, or,
//! with `--end-with-peers` (the hosts without the run's ending process), once the other hosts'
//! bridges are gone, and prints what it forwarded and what it refused.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use bridge::{Bridge, BridgeSpec, Grant, Security, TlsFiles};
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
    /// Zenoh endpoint to listen on (repeatable), e.g. quic/10.0.0.2:7447.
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
    /// Another host of the run and the topics it sends and receives, NAME:SENDS:RECEIVES with
    /// topics comma-separated (repeatable), e.g. gpu:scene_task,pose_batch:rgbd_frame.
    #[arg(long)]
    peer: Vec<String>,
    /// The deployment's CA certificate (PEM): with --tls-certificate and --tls-key, the links
    /// are mutual TLS with access control; without, plain TCP on loopback.
    #[arg(long, requires_all = ["tls_certificate", "tls_key"])]
    tls_ca: Option<PathBuf>,
    /// This host's certificate (PEM), signed by the CA, its common name the host's name.
    #[arg(long, requires = "tls_ca")]
    tls_certificate: Option<PathBuf>,
    /// This host's private key (PEM).
    #[arg(long, requires = "tls_ca")]
    tls_key: Option<PathBuf>,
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
    let peers = args
        .peer
        .iter()
        .map(|p| Grant::parse(p).map_err(|e| anyhow::anyhow!("--peer {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let security = match (&args.tls_ca, &args.tls_certificate, &args.tls_key) {
        (Some(ca), Some(certificate), Some(key)) => {
            // The launcher has checked that the files are there.
            if args.listen.iter().chain(&args.connect).any(|e| e.starts_with("tls/")) {
                eprintln!(
                    "bridge {}: warning: zenoh's tls/ link reads and writes one TLS stream at once and \
                     can lose a message under load (eclipse-zenoh/zenoh#2557); quic/ takes the same \
                     certificates without that defect",
                    args.host
                );
            }
            if !bridge::security::count_refusals() {
                eprintln!("bridge {}: access-control refusals cannot be counted here", args.host);
            }
            Security::Tls(TlsFiles { ca: ca.clone(), certificate: certificate.clone(), key: key.clone() })
        }
        _ => {
            eprintln!(
                "bridge {}: plain tcp/ on loopback: the hosts are not authenticated and anything on \
                 this machine can connect; across machines use quic/ endpoints",
                args.host
            );
            Security::LoopbackTcp
        }
    };
    let names: Vec<String> = peers.iter().map(|p| p.host.clone()).collect();
    let spec = BridgeSpec {
        run: args.run.clone(),
        host: args.host.clone(),
        domain: process.env.run.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        security,
        send: topics(&args.send, "send")?,
        receive: topics(&args.receive, "receive")?,
        relay: args.relay.clone(),
        peers,
        sizes: graph::sizes,
    };
    let mut bridge = Bridge::open(spec)?;
    // Within the launcher's own start-up deadline, so that the error says which host is missing.
    let wait = Duration::from_millis(args.connect_timeout_ms.saturating_sub(2_000).max(1_000));
    if !bridge.connect(wait)? {
        return Ok(());
    }
    process.ready()?;
    eprintln!("bridge {}: joined {}", args.host, names.join(", "));
    let traffic = bridge.run(args.end_with_peers)?;
    eprintln!("bridge {}: {traffic}", args.host);
    Ok(())
}
