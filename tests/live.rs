//! `reorient launch --live`: the graph's Foxglove views served over Foxglove's WebSocket
//! protocol while it runs. A client connects as Foxglove does, finds the recorder's channels
//! advertised with the recorder's schemas, subscribes to the camera and gets a frame.
//!
//! The graph's processes are separate binary crates: this test builds the ones it runs with the
//! cargo that runs the tests, into the target directory of the `reorient` under test.

use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use record::views::View;
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The processes of `launch.toml` and the live view, checked to be built.
const PROCESSES: [&str; 8] =
    ["camera-replay", "perception", "grasp", "sampler", "executor", "world", "recorder", "live"];

/// The subprotocol of the foxglove crate's server whose advertisements carry the schemas.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Models, the scene set and ONNX Runtime load within this, in a debug build too.
const STARTUP: Duration = Duration::from_secs(300);

/// `cargo build` of the processes, next to the `reorient` under test.
fn build_processes() {
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_reorient"));
    let profile_dir = exe.parent().expect("the binary's directory");
    let mut cmd = Command::new(env!("CARGO"));
    // The whole workspace, as tests/graph.rs builds it: a subset of packages would unify other
    // features and rebuild the dependencies.
    cmd.current_dir(env!("CARGO_MANIFEST_DIR")).args(["build", "--locked", "--workspace", "--bins"]);
    if profile_dir.file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    let out = cmd.output().expect("run cargo build");
    assert!(out.status.success(), "building the processes failed:\n{}", String::from_utf8_lossy(&out.stderr));
    for name in PROCESSES {
        let bin = profile_dir.join(format!("reorient-{name}"));
        assert!(bin.exists(), "{} was not built", bin.display());
    }
}

/// Every line of the child's stdout and stderr, as they come.
fn lines_of(child: &mut Child) -> Receiver<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    let stdout: Box<dyn Read + Send> = Box::new(child.stdout.take().expect("piped stdout"));
    let stderr: Box<dyn Read + Send> = Box::new(child.stderr.take().expect("piped stderr"));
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
    rx
}

/// The next line containing `needle`, keeping every line read in `log`.
fn wait_for(lines: &Receiver<String>, needle: &str, log: &mut Vec<String>) -> String {
    let deadline = Instant::now() + STARTUP;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok(line) => {
                log.push(line.clone());
                if line.contains(needle) {
                    return line;
                }
            }
            Err(RecvTimeoutError::Timeout) => panic!("no {needle:?} within {STARTUP:?}:\n{}", log.join("\n")),
            Err(RecvTimeoutError::Disconnected) => {
                panic!("the launch ended before {needle:?}:\n{}", log.join("\n"))
            }
        }
    }
}

/// The next message of the socket (a read timeout fails the test rather than hanging it).
fn next(socket: &mut WebSocket<MaybeTlsStream<TcpStream>>) -> Message {
    socket.read().expect("a message from the live view")
}

#[test]
fn live_view_serves_the_recorders_channels_and_a_camera_frame() {
    build_processes();
    let mut child = Command::new(env!("CARGO_BIN_EXE_reorient"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["launch", "--episodes", "1", "--no-record", "--live", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start reorient launch");
    let lines = lines_of(&mut child);
    let mut log = Vec::new();
    let line = wait_for(&lines, "live: Foxglove WebSocket on ws://", &mut log);
    let url =
        line[line.find("ws://").expect("a ws:// address")..].split_whitespace().next().expect("the url");

    let mut request = url.into_client_request().expect("a request");
    request.headers_mut().insert("sec-websocket-protocol", HeaderValue::from_static(SUBPROTOCOL));
    let (mut socket, response) = tungstenite::connect(request).expect("connect to the live view");
    assert_eq!(response.headers()["sec-websocket-protocol"], SUBPROTOCOL);
    if let MaybeTlsStream::Plain(tcp) = socket.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_secs(120))).expect("a read timeout");
    }

    // Every view is advertised with the recorder's schema name, encodings and schema.
    let mut advertised: Vec<Value> = Vec::new();
    while advertised.len() < View::ALL.len() {
        if let Message::Text(text) = next(&mut socket) {
            let msg: Value = serde_json::from_str(text.as_str()).expect("json");
            if msg["op"] == "advertise" {
                advertised.extend(msg["channels"].as_array().expect("channels").iter().cloned());
            }
        }
    }
    let channel = |topic: &str| {
        advertised.iter().find(|c| c["topic"] == topic).unwrap_or_else(|| panic!("{topic} not advertised"))
    };
    for view in View::ALL {
        let c = channel(view.topic());
        assert_eq!(c["schemaName"], view.schema_name(), "{}", view.topic());
        assert_eq!(c["encoding"], "json", "{}", view.topic());
        assert_eq!(c["schemaEncoding"], "jsonschema", "{}", view.topic());
        assert_eq!(c["schema"], view.schema(), "{}", view.topic());
    }
    for (topic, schema) in [
        ("/camera/rgb", "foxglove.RawImage"),
        ("/outcome", "reorient.Outcome"),
        ("/scene", "foxglove.SceneUpdate"),
    ] {
        assert_eq!(channel(topic)["schemaName"], schema);
    }

    // Subscribed at any time, the camera's latest frame comes at once, or the first one when it
    // is published.
    let rgb = channel("/camera/rgb")["id"].as_u64().expect("a channel id");
    let subscribe = json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": rgb}]});
    socket.send(Message::text(subscribe.to_string())).expect("subscribe");
    let data = loop {
        if let Message::Binary(data) = next(&mut socket) {
            break data;
        }
    };
    // Message data: opcode 0x01, subscription id (u32 LE), log time (u64 LE), the payload.
    assert_eq!(data[0], 0x01, "not a message data frame");
    assert_eq!(u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")), 1);
    let log_time = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
    assert!(log_time > 0);
    let image: Value = serde_json::from_slice(&data[13..]).expect("the image's json");
    assert_eq!((image["width"].as_u64(), image["height"].as_u64()), (Some(320), Some(240)));
    assert_eq!(image["encoding"], "rgb8");
    assert_eq!(image["data"].as_str().map(str::len), Some(320 * 240 * 3 / 3 * 4), "base64 of the pixels");
    drop(socket);

    // The run ends by itself after its episode; the live view exits with it, with its counts.
    let status = child.wait().expect("wait for reorient launch");
    log.extend(lines.iter());
    let log = log.join("\n");
    assert!(status.success(), "reorient launch failed ({status}):\n{log}");
    assert!(log.contains("live: saw "), "the live view's counts are missing:\n{log}");
}
