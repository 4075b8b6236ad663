//! The live view's delay: from the live process receiving a message off the graph (the
//! WebSocket message's log time, on the graph's monotonic clock) to a client on this machine
//! holding its view, per channel, over a whole run with every view subscribed.
//!
//! `cargo run --release --example live_delay -- [EPISODES]` (default 4) from the repository
//! root, after `cargo build --release --workspace --bins`: it launches the demo graph with
//! `--live 127.0.0.1:0 --no-record`, subscribes to every channel it advertises, and prints
//! p50 / p90 / max of the delay and the bytes per message of each channel.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Duration;

use pipeline::clock::now_ns;
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const SUBPROTOCOL: &str = "foxglove.sdk.v1";

fn main() -> anyhow::Result<()> {
    let episodes: u32 = std::env::args().nth(1).map_or(Ok(4), |a| a.parse())?;
    let exe = std::env::current_exe()?;
    let reorient = exe.parent().and_then(|d| d.parent()).map(|d| d.join("reorient"));
    let reorient = reorient.filter(|p| p.exists()).ok_or_else(|| anyhow::anyhow!("build reorient first"))?;
    let mut child = Command::new(reorient)
        .args(["launch", "--episodes", &episodes.to_string(), "--no-record", "--live", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()?;
    // The launcher prints its processes' lines on its stdout, the live view's address among them.
    let stdout = child.stdout.take().ok_or_else(|| anyhow::anyhow!("no stdout"))?;
    let mut lines = BufReader::new(stdout).lines();
    let url = loop {
        let line = lines.next().ok_or_else(|| anyhow::anyhow!("launch ended before the live view"))??;
        if let Some(at) = line.find("ws://") {
            break line[at..].split_whitespace().next().unwrap_or_default().to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});

    let mut request = url.as_str().into_client_request()?;
    request.headers_mut().insert("sec-websocket-protocol", HeaderValue::from_static(SUBPROTOCOL));
    let (mut socket, _) = tungstenite::connect(request)?;
    if let MaybeTlsStream::Plain(tcp) = socket.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_millis(500)))?;
    }
    let mut topics: BTreeMap<u64, String> = BTreeMap::new();
    let mut delays: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut sizes: BTreeMap<String, u64> = BTreeMap::new();
    loop {
        match read(&mut socket) {
            Read::Message(Message::Text(text)) => {
                let msg: Value = serde_json::from_str(text.as_str())?;
                if msg["op"] == "advertise" {
                    let mut subscriptions = Vec::new();
                    for c in msg["channels"].as_array().into_iter().flatten() {
                        let id = c["id"].as_u64().unwrap_or_default();
                        let sub = topics.len() as u64 + 1;
                        topics.insert(sub, c["topic"].as_str().unwrap_or_default().to_string());
                        subscriptions.push(json!({"id": sub, "channelId": id}));
                    }
                    socket.send(Message::text(
                        json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
                    ))?;
                }
            }
            Read::Message(Message::Binary(data)) if data.len() > 13 && data[0] == 1 => {
                let now = now_ns();
                let sub = u64::from(u32::from_le_bytes(data[1..5].try_into()?));
                let log_time = u64::from_le_bytes(data[5..13].try_into()?);
                let topic = topics.get(&sub).cloned().unwrap_or_default();
                delays.entry(topic.clone()).or_default().push(now.saturating_sub(log_time) as f64 / 1e6);
                *sizes.entry(topic).or_default() += (data.len() - 13) as u64;
            }
            Read::Message(_) | Read::Idle => {}
            Read::Closed => break,
        }
        if child.try_wait()?.is_some() {
            break;
        }
    }
    println!("| channel | messages | kB / message | delay p50, ms | p90 | max |");
    println!("|---|---|---|---|---|---|");
    for (topic, d) in &mut delays {
        d.sort_by(f64::total_cmp);
        let at = |q: f64| d[((d.len() - 1) as f64 * q).round() as usize];
        let kb = sizes[topic] as f64 / 1e3 / d.len() as f64;
        println!("| {topic} | {} | {kb:.1} | {:.2} | {:.2} | {:.2} |", d.len(), at(0.5), at(0.9), at(1.0));
    }
    Ok(())
}

enum Read {
    Message(Message),
    Idle,
    Closed,
}

fn read(socket: &mut WebSocket<MaybeTlsStream<TcpStream>>) -> Read {
    match socket.read() {
        Ok(m) => Read::Message(m),
        Err(tungstenite::Error::Io(e))
            if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
        {
            Read::Idle
        }
        Err(_) => Read::Closed,
    }
}
