//! `reorient launch --live`: the graph's Foxglove views served over Foxglove's WebSocket
//! protocol while it runs. A client connects as Foxglove does, finds the recorder's channels
//! advertised with the recorder's schemas and encodings, subscribes to every one and decodes a
//! message of each: protobuf of the SDK's schemas, JSON of ours. On a graph across hosts the
//! live view runs on the recorder's host and serves the topics of the other host too.
//!
//! The graph's processes are separate binary crates: this test builds the ones it runs with the
//! cargo that runs the tests, into the target directory of the `reorient` under test.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use base64::Engine as _;
use foxglove::schemas::{FrameTransform, Grid, PointCloud, PosesInFrame, RawImage, SceneUpdate};
use prost::Message as _;
use record::views::View;
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

mod common;

/// The processes of `launch.toml` and the live view, and the bridge of a graph across hosts,
/// checked to be built.
const PROCESSES: [&str; 9] =
    ["camera-replay", "perception", "grasp", "sampler", "executor", "world", "recorder", "live", "bridge"];

/// Episodes a run goes on for: the demo set's third looks again after a release, so every view
/// has had a message by then.
const EPISODES: &str = "4";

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

/// Starts `reorient launch ARGS --live 127.0.0.1:0` and connects to its live view as Foxglove
/// does; returns the launch, its lines so far and the socket.
fn launch_and_connect(
    args: &[&str],
) -> (Child, Receiver<String>, Vec<String>, WebSocket<MaybeTlsStream<TcpStream>>) {
    build_processes();
    let mut child = Command::new(env!("CARGO_BIN_EXE_reorient"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("launch")
        .args(args)
        .args(["--episodes", EPISODES, "--no-record", "--live", "127.0.0.1:0"])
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
    (child, lines, log, socket)
}

/// Every view's channel, advertised with the recorder's schema name, encodings and schema
/// (binary schemas in base64, as the protocol carries them); their ids by topic.
fn advertised_views(socket: &mut WebSocket<MaybeTlsStream<TcpStream>>) -> BTreeMap<String, u64> {
    let mut advertised: Vec<Value> = Vec::new();
    while advertised.len() < View::ALL.len() {
        if let Message::Text(text) = next(socket) {
            let msg: Value = serde_json::from_str(text.as_str()).expect("json");
            if msg["op"] == "advertise" {
                advertised.extend(msg["channels"].as_array().expect("channels").iter().cloned());
            }
        }
    }
    let mut ids = BTreeMap::new();
    for view in View::ALL {
        let c = advertised
            .iter()
            .find(|c| c["topic"] == view.topic())
            .unwrap_or_else(|| panic!("{} not advertised", view.topic()));
        let schema = view.schema();
        assert_eq!(c["schemaName"], view.schema_name(), "{}", view.topic());
        assert_eq!(c["encoding"], view.message_encoding(), "{}", view.topic());
        assert_eq!(c["schemaEncoding"], schema.encoding, "{}", view.topic());
        let data = c["schema"].as_str().expect("a schema");
        let data = match schema.encoding {
            "protobuf" => base64::engine::general_purpose::STANDARD.decode(data).expect("base64"),
            _ => data.as_bytes().to_vec(),
        };
        assert_eq!(data, &*schema.data, "{}", view.topic());
        ids.insert(view.topic().to_string(), c["id"].as_u64().expect("a channel id"));
    }
    ids
}

/// Decodes one message of `view` as its schema says; a short description of it.
fn decode(view: View, data: &[u8]) -> String {
    match view.schema_name() {
        "foxglove.RawImage" => {
            let image = RawImage::decode(data).expect("a RawImage");
            let channels = match image.encoding.as_str() {
                "rgb8" => 3,
                "32FC1" => 4,
                _ => 1,
            };
            assert_eq!((image.width, image.height), (320, 240), "{view:?}");
            assert_eq!(image.data.len(), 320 * 240 * channels, "{view:?}: the pixels themselves");
            image.encoding
        }
        "foxglove.Grid" => format!("{} columns", Grid::decode(data).expect("a Grid").column_count),
        "foxglove.PointCloud" => {
            format!("{} points", PointCloud::decode(data).expect("a PointCloud").data.len() / 24)
        }
        "foxglove.PosesInFrame" => {
            format!("{} poses", PosesInFrame::decode(data).expect("PosesInFrame").poses.len())
        }
        "foxglove.FrameTransform" => FrameTransform::decode(data).expect("a FrameTransform").child_frame_id,
        "foxglove.SceneUpdate" => {
            format!("{} entities", SceneUpdate::decode(data).expect("a SceneUpdate").entities.len())
        }
        _ => {
            let json: Value = serde_json::from_slice(data).expect("json");
            assert!(json["timestamp"]["sec"].is_u64(), "{view:?}: {json}");
            format!("episode {}", json["episode"])
        }
    }
}

/// Subscribes to every view and decodes messages until each has given one (or the run ends).
fn decode_one_of_each(
    socket: &mut WebSocket<MaybeTlsStream<TcpStream>>,
    ids: &BTreeMap<String, u64>,
) -> BTreeMap<String, String> {
    let views: Vec<View> = View::ALL.to_vec();
    let subscriptions: Vec<Value> =
        views.iter().enumerate().map(|(i, v)| json!({"id": i, "channelId": ids[v.topic()]})).collect();
    socket
        .send(Message::text(json!({"op": "subscribe", "subscriptions": subscriptions}).to_string()))
        .expect("subscribe");
    let mut decoded = BTreeMap::new();
    while decoded.len() < views.len() {
        let data = match socket.read() {
            Ok(Message::Binary(data)) => data,
            Ok(_) => continue,
            // The run ended (the server closed): the assertion below says what was missing.
            Err(_) => break,
        };
        // Message data: opcode 0x01, subscription id (u32 LE), log time (u64 LE), the payload.
        assert_eq!(data[0], 0x01, "not a message data frame");
        let sub = u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")) as usize;
        let log_time = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
        assert!(log_time > 0);
        let view = views[sub];
        decoded.entry(view.topic().to_string()).or_insert_with(|| decode(view, &data[13..]));
    }
    let missing: Vec<&str> = views.iter().map(|v| v.topic()).filter(|t| !decoded.contains_key(*t)).collect();
    assert!(missing.is_empty(), "no message on {missing:?} (decoded {decoded:?})");
    decoded
}

/// Waits for the run to end by itself: the live view exits with it, with its counts.
fn ends_with_counts(mut child: Child, lines: Receiver<String>, mut log: Vec<String>) -> String {
    let status = child.wait().expect("wait for reorient launch");
    log.extend(lines.iter());
    let log = log.join("\n");
    assert!(status.success(), "reorient launch failed ({status}):\n{log}");
    assert!(log.contains("live: saw "), "the live view's counts are missing:\n{log}");
    log
}

#[test]
fn live_view_serves_the_recorders_channels_and_every_one_decodes() {
    let (child, lines, log, mut socket) = launch_and_connect(&[]);
    let ids = advertised_views(&mut socket);
    let decoded = decode_one_of_each(&mut socket, &ids);
    assert_eq!(decoded["/camera/rgb"], "rgb8");
    assert_eq!(decoded["/camera/depth"], "32FC1");
    drop(socket);
    ends_with_counts(child, lines, log);
}

#[test]
fn live_view_of_a_graph_across_hosts_serves_every_hosts_topics() {
    // The recorder's host, arm, serves it; perception, grasps and the sampler run on gpu.
    let dir = tempfile::tempdir().unwrap();
    let (file, _) = common::two_hosts_on_a_free_port(dir.path());
    let scenes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("recordings/demo.mcap");
    let (file, scenes) = (file.to_str().unwrap(), scenes.to_str().unwrap());
    let (child, lines, log, mut socket) = launch_and_connect(&[file, "--scenes", scenes]);
    let ids = advertised_views(&mut socket);
    let decoded = decode_one_of_each(&mut socket, &ids);
    for crossing in ["/perception/heightmap", "/perception/mask", "/grasps/pick", "/sampler/poses"] {
        assert!(decoded.contains_key(crossing), "{crossing}");
    }
    drop(socket);
    ends_with_counts(child, lines, log);
}
