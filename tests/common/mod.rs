//! What more than one test binary needs.

use std::path::{Path, PathBuf};

/// The shipped two-host graph (`launch.two-hosts.toml`) written into `dir` with its QUIC
/// endpoint moved to a UDP port free on loopback now, so that two tests (or a run of the graph
/// beside the tests) never race for the shipped port. Returns the file and the endpoint. The
/// copy's relative paths point into `dir`: name the scenes and the recording on the command.
pub fn two_hosts_on_a_free_port(dir: &Path) -> (PathBuf, String) {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("launch.two-hosts.toml");
    let text = std::fs::read_to_string(&shipped).expect("read launch.two-hosts.toml");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free UDP port on loopback")
        .port();
    let endpoint = format!("quic/127.0.0.1:{port}");
    assert!(text.contains("quic/127.0.0.1:7447"), "launch.two-hosts.toml no longer uses quic/127.0.0.1:7447");
    let file = dir.join("two-hosts.toml");
    std::fs::write(&file, text.replace("quic/127.0.0.1:7447", &endpoint)).expect("write the two-host graph");
    (file, endpoint)
}
