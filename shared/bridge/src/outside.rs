//! An outside peer: a Zenoh session that is not a bridge of the run, for checking that a
//! deployment lets no one else in (the tests of the bridge and of the launched graph use it).

use std::path::Path;
use std::time::{Duration, Instant};

use zenoh::Wait;

/// How an outside peer tries to connect.
pub enum Credentials<'a> {
    /// Plain TCP.
    None,
    /// TLS trusting `ca`, presenting no certificate.
    CaOnly(&'a Path),
    /// Mutual TLS: `ca`, and a certificate and key to present.
    Certificate { ca: &'a Path, certificate: &'a Path, key: &'a Path },
}

/// A Zenoh session in client mode that tries `endpoint` once with `credentials`.
pub fn connect(endpoint: &str, credentials: Credentials) -> zenoh::Result<zenoh::Session> {
    let mut config = zenoh::Config::default();
    let s = |p: &Path| format!("{:?}", p.display().to_string());
    let mut entries = vec![
        ("mode", "\"client\"".to_string()),
        ("connect/endpoints", format!("[{endpoint:?}]")),
        ("scouting/multicast/enabled", "false".into()),
    ];
    let (ca, files) = match credentials {
        Credentials::None => (None, None),
        Credentials::CaOnly(ca) => (Some(ca), None),
        Credentials::Certificate { ca, certificate, key } => (Some(ca), Some((certificate, key))),
    };
    if let Some(ca) = ca {
        entries.push(("transport/link/tls/root_ca_certificate", s(ca)));
        entries.push(("transport/link/tls/verify_name_on_connect", "false".into()));
    }
    if let Some((certificate, key)) = files {
        entries.push(("transport/link/tls/enable_mtls", "true".into()));
        entries.push(("transport/link/tls/connect_certificate", s(certificate)));
        entries.push(("transport/link/tls/connect_private_key", s(key)));
    }
    for (k, v) in entries {
        config.insert_json5(k, &v)?;
    }
    zenoh::open(config).wait()
}

/// Puts `bytes` on `key` `n` times once `peer` knows a subscriber of it (a Zenoh client sends
/// only what someone subscribes to); `Ok(false)` if none appears within `wait`.
pub fn put_when_matched(
    peer: &zenoh::Session,
    key: &str,
    bytes: &[u8],
    n: usize,
    wait: Duration,
) -> zenoh::Result<bool> {
    let publisher = peer.declare_publisher(key.to_string()).wait()?;
    let deadline = Instant::now() + wait;
    while !publisher.matching_status().wait()?.matching() {
        if Instant::now() > deadline {
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for _ in 0..n {
        publisher.put(bytes.to_vec()).wait()?;
    }
    Ok(true)
}
