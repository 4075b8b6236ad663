//! Who may join a graph across hosts, and what each host may say there.
//!
//! - **Identity**: over `quic/` and `tls/` endpoints every link is mutual TLS: a host presents a certificate
//!   signed by the deployment's CA ([`crate::certs`]) and accepts only peers that do, so a peer
//!   without one is refused at the handshake. A host *is* its certificate's common name.
//! - **Authority**: Zenoh's access control, default deny, lets each host (by that common name)
//!   put only the topics the launch file gives it and its own lifecycle key, declare
//!   subscribers only for what it receives, and announce only its own presence
//!   ([`access_control`]). A CA-signed certificate of another name gets nothing.
//! - **Plain `tcp/`** carries no identity at all; the launch file allows it only on loopback,
//!   and the bridge says so when it starts.
//!
//! Refusals are counted, not fatal: [`count_refusals`] hooks Zenoh's access-control decisions
//! so that the bridge can report them.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use msgs::Topic;
use serde_json::{Value, json};

/// How a bridge's links are secured.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Plain TCP on loopback: no authentication, no encryption.
    LoopbackTcp,
    /// Mutual TLS with the deployment's CA, and access control by certificate name.
    Tls(TlsFiles),
}

/// A host's PEM files: the deployment's CA certificate, the host's certificate and its key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    pub ca: PathBuf,
    pub certificate: PathBuf,
    pub key: PathBuf,
}

/// What a host of the run exchanges with the others: what the access control grants it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grant {
    pub host: String,
    /// Topics it publishes for the other hosts.
    pub sends: Vec<Topic>,
    /// Topics it subscribes from the other hosts.
    pub receives: Vec<Topic>,
}

impl Grant {
    /// `NAME:SENDS:RECEIVES`, topics comma-separated (either list may be empty), as the
    /// bridge process takes it: `gpu:scene_task,pose_batch:rgbd_frame`.
    pub fn parse(text: &str) -> Result<Grant, String> {
        let mut parts = text.split(':');
        let (Some(host), Some(sends), Some(receives), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(format!("{text:?}: expected NAME:SENDS:RECEIVES (topics comma-separated)"));
        };
        let topics = |list: &str| -> Result<Vec<Topic>, String> {
            list.split(',')
                .filter(|t| !t.is_empty())
                .map(|t| {
                    Topic::by_name(t).ok_or_else(|| {
                        let known: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
                        format!("{text:?}: no topic {t:?}; known: {}", known.join(", "))
                    })
                })
                .collect()
        };
        if host.is_empty() {
            return Err(format!("{text:?}: no host name"));
        }
        Ok(Grant { host: host.into(), sends: topics(sends)?, receives: topics(receives)? })
    }
}

/// Zenoh keys of a run, in one place for the bridge and its access control.
pub(crate) mod keys {
    use msgs::Topic;

    /// The prefix of every key of run `run`.
    pub fn run(run: &str) -> String {
        format!("reorient/{run}/")
    }

    pub fn topic(run: &str, topic: Topic) -> String {
        format!("{}topic/{}", self::run(run), topic.name())
    }

    pub fn lifecycle(run: &str, host: &str) -> String {
        format!("{}lifecycle/{host}", self::run(run))
    }

    pub fn host(run: &str, host: &str) -> String {
        format!("{}host/{host}", self::run(run))
    }
}

/// The Zenoh id of host `host`'s bridge: its name's bytes in hex (names are at most 12 bytes of
/// letters, digits and '-'), so that refusals can name the host a link claims to be.
pub fn zenoh_id(host: &str) -> String {
    host.bytes().map(|b| format!("{b:02x}")).collect()
}

/// The host whose bridge has Zenoh id `zid`, if any of `hosts`.
pub fn host_of_zid<'a>(zid: &str, hosts: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    hosts.into_iter().find(|h| zenoh_id(h) == zid)
}

/// Zenoh's `access_control` section for host `host` of run `run` whose peers are `peers`: default
/// deny; each peer, known by its certificate's common name, may put its own topics and
/// lifecycle key, subscribe to what it receives and to the other hosts' lifecycle keys, and
/// announce and watch presence; everything this host sends out on the run's keys may go.
pub fn access_control(run: &str, host: &str, peers: &[Grant]) -> Value {
    let mut rules = vec![json!({
        "id": "out",
        "messages": ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                     "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
        "flows": ["egress"],
        "permission": "allow",
        "key_exprs": [format!("{}**", keys::run(run))],
    })];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for peer in peers {
        let h = &peer.host;
        let mut puts: Vec<String> = peer.sends.iter().map(|&t| keys::topic(run, t)).collect();
        puts.push(keys::lifecycle(run, h));
        let mut reads: Vec<String> = peer.receives.iter().map(|&t| keys::topic(run, t)).collect();
        reads.push(keys::lifecycle(run, host));
        reads.extend(peers.iter().filter(|p| &p.host != h).map(|p| keys::lifecycle(run, &p.host)));
        // Watching presence: zenoh also checks a peer's interest in tokens under any key as
        // this kind (its publishers' and subscribers' interests carry it), and tokens exist
        // only under the hosts' keys, so the run's whole key space is granted.
        let presence = format!("{}**", keys::run(run));
        let mut own = vec![format!("{h}-put"), format!("{h}-token"), format!("{h}-presence")];
        rules.push(json!({"id": format!("{h}-put"), "messages": ["put"], "flows": ["ingress"],
                          "permission": "allow", "key_exprs": puts}));
        rules.push(json!({"id": format!("{h}-token"), "messages": ["liveliness_token"],
                          "flows": ["ingress"], "permission": "allow",
                          "key_exprs": [keys::host(run, h)]}));
        rules.push(json!({"id": format!("{h}-presence"),
                          "messages": ["declare_liveliness_subscriber", "liveliness_query"],
                          "flows": ["ingress"], "permission": "allow", "key_exprs": [presence]}));
        rules.push(json!({"id": format!("{h}-read"), "messages": ["declare_subscriber"],
                          "flows": ["ingress"], "permission": "allow", "key_exprs": reads}));
        own.push(format!("{h}-read"));
        own.push("out".into());
        subjects.push(json!({"id": h, "cert_common_names": [h]}));
        policies.push(json!({"rules": own, "subjects": [h]}));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Ingress messages Zenoh's access control refused, by the refused link's Zenoh id, the kind of
/// message and its key.
pub type Refusals = BTreeMap<(String, String, String), u64>;

static REFUSALS: Mutex<Refusals> = Mutex::new(BTreeMap::new());
static INSTALLED: OnceLock<bool> = OnceLock::new();

/// Where Zenoh decides access, and logs each decision (at trace level).
const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// Counts, for this process, every ingress message Zenoh's access control refuses
/// ([`refusals`]). Zenoh reports its decisions only through `tracing`, so this installs the
/// process's `tracing` subscriber, listening to that one module: `false` when another
/// subscriber was installed first (then nothing is counted).
pub fn count_refusals() -> bool {
    *INSTALLED.get_or_init(|| {
        use tracing_subscriber::layer::SubscriberExt;
        use tracing_subscriber::{Layer, filter::Targets};
        let filter = Targets::new().with_target(ACL_TARGET, tracing::Level::TRACE);
        let subscriber = tracing_subscriber::registry().with(RefusalLayer.with_filter(filter));
        tracing::subscriber::set_global_default(subscriber).is_ok()
    })
}

/// Whether [`count_refusals`] installed its counter in this process.
pub fn counting() -> bool {
    INSTALLED.get().copied().unwrap_or(false)
}

/// What has been refused so far in this process.
pub fn refusals() -> Refusals {
    REFUSALS.lock().map(|r| r.clone()).unwrap_or_default()
}

struct RefusalLayer;

thread_local! {
    /// Whether this thread is inside Zenoh's computing of a key's permissions: it decides every
    /// kind of message for the key at once, and those decisions are not messages.
    static COMPUTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The last kind Zenoh decides when it computes a key's permissions.
const LAST_COMPUTED_KIND: &str = "Declare Liveliness Subscriber";

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        let mut text = String::new();
        event.record(&mut MessageText(&mut text));
        let Some(line) = parse_line(&text) else { return };
        let refusal = match line {
            AclLine::Computing => {
                COMPUTING.set(true);
                return;
            }
            AclLine::Decision { kind, refusal } => {
                if COMPUTING.get() {
                    if kind == LAST_COMPUTED_KIND {
                        COMPUTING.set(false);
                    }
                    return;
                }
                refusal
            }
            AclLine::Cached { refusal } => refusal,
        };
        if let Some(refusal) = refusal
            && let Ok(mut counts) = REFUSALS.lock()
        {
            *counts.entry(refusal).or_default() += 1;
        }
    }
}

/// One of Zenoh's access-control trace lines, as far as counting goes.
#[derive(Debug, PartialEq, Eq)]
enum AclLine {
    /// `ACL (ingress): caching permissions for KEY ...`: the decisions that follow on this
    /// thread are the key's permissions, not messages.
    Computing,
    /// `ZID on SUBJECT is [un]authorized to KIND (FLOW) on KEY`: a message's decision, or one
    /// of a computation's; the refusal when it is an ingress one.
    Decision { kind: String, refusal: Option<(String, String, String)> },
    /// `Using cached result: ZID is [un]authorized to KIND (FLOW) on KEY`: always a message's.
    Cached { refusal: Option<(String, String, String)> },
}

struct MessageText<'a>(&'a mut String);

impl tracing::field::Visit for MessageText<'_> {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            *self.0 = format!("{value:?}");
        }
    }
}

/// Reads one of Zenoh's access-control lines (see [`AclLine`]); `None` for any other.
fn parse_line(text: &str) -> Option<AclLine> {
    if text.contains("caching permissions for") {
        return Some(AclLine::Computing);
    }
    let (who, rest, refused) = match text.split_once(" is unauthorized to ") {
        Some((who, rest)) => (who, rest, true),
        None => text.split_once(" is authorized to ").map(|(w, r)| (w, r, false))?,
    };
    let (kind, flow_key) = rest.split_once(" (")?;
    let (flow, key) = flow_key.split_once(") on ")?;
    let (cached, zid) = match who.strip_prefix("Using cached result: ") {
        Some(zid) => (true, zid),
        None => (false, who),
    };
    let zid = zid.split_whitespace().next()?;
    let refusal =
        (refused && flow == "ingress").then(|| (zid.to_string(), kind.to_string(), key.to_string()));
    Some(if cached { AclLine::Cached { refusal } } else { AclLine::Decision { kind: kind.into(), refusal } })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grants_round_trip_and_bad_ones_say_why() {
        let g = Grant {
            host: "gpu".into(),
            sends: vec![Topic::SceneTask, Topic::PoseBatch],
            receives: vec![Topic::RgbdFrame],
        };
        // The form the launcher writes (`launch::Config::with_bridges`).
        assert_eq!(Grant::parse("gpu:scene_task,pose_batch:rgbd_frame"), Ok(g));
        let empty = Grant::parse("cam::").unwrap();
        assert!(empty.sends.is_empty() && empty.receives.is_empty());
        assert!(Grant::parse("gpu:scene_task").unwrap_err().contains("NAME:SENDS:RECEIVES"));
        assert!(Grant::parse("gpu:nope:").unwrap_err().contains("no topic \"nope\""));
        assert!(Grant::parse(":scene_task:").unwrap_err().contains("no host name"));
    }

    #[test]
    fn zenoh_ids_name_their_hosts() {
        assert_eq!(zenoh_id("arm"), "61726d");
        assert_eq!(host_of_zid("677075", ["arm", "gpu"]), Some("gpu"));
        assert_eq!(host_of_zid("abcdef", ["arm", "gpu"]), None);
    }

    #[test]
    fn refusals_are_read_from_zenohs_lines() {
        let key = "reorient/r/topic/rgbd_frame";
        let want = Some(("677075".into(), "Put".into(), key.into()));
        let first = format!("677075 on lo+gpu+tls+677075 is unauthorized to Put (ingress) on {key}");
        assert_eq!(parse_line(&first), Some(AclLine::Decision { kind: "Put".into(), refusal: want.clone() }));
        let cached = format!("Using cached result: 677075 is unauthorized to Put (ingress) on {key}");
        assert_eq!(parse_line(&cached), Some(AclLine::Cached { refusal: want }));
        let allowed = "677075 on gpu is authorized to Declare Liveliness Subscriber (ingress) on k";
        let kind = LAST_COMPUTED_KIND.to_string();
        assert_eq!(parse_line(allowed), Some(AclLine::Decision { kind, refusal: None }));
        let egress = "Using cached result: 677075 is unauthorized to Put (egress) on k";
        assert_eq!(parse_line(egress), Some(AclLine::Cached { refusal: None }));
        assert_eq!(parse_line("ACL (ingress): caching permissions for `k` ..."), Some(AclLine::Computing));
        assert_eq!(parse_line("Access control is enabled"), None);
    }

    #[test]
    fn each_peer_may_put_only_its_own_topics() {
        let peers = [
            Grant { host: "gpu".into(), sends: vec![Topic::PoseBatch], receives: vec![Topic::RgbdFrame] },
            Grant { host: "cam".into(), sends: vec![Topic::RgbdFrame], receives: vec![] },
        ];
        let acl = access_control("r", "arm", &peers);
        assert_eq!(acl["default_permission"], "deny");
        let rule =
            |id: &str| acl["rules"].as_array().unwrap().iter().find(|r| r["id"] == id).unwrap().clone();
        assert_eq!(
            rule("gpu-put")["key_exprs"],
            json!(["reorient/r/topic/pose_batch", "reorient/r/lifecycle/gpu"])
        );
        assert_eq!(
            rule("gpu-read")["key_exprs"],
            json!(["reorient/r/topic/rgbd_frame", "reorient/r/lifecycle/arm", "reorient/r/lifecycle/cam"])
        );
        assert_eq!(
            rule("cam-put")["key_exprs"],
            json!(["reorient/r/topic/rgbd_frame", "reorient/r/lifecycle/cam"])
        );
        assert_eq!(rule("gpu-token")["key_exprs"], json!(["reorient/r/host/gpu"]));
        assert_eq!(rule("gpu-presence")["key_exprs"], json!(["reorient/r/**"]));
        assert_eq!(acl["subjects"][0], json!({"id": "gpu", "cert_common_names": ["gpu"]}));
        let gpu_rules = acl["policies"][0]["rules"].as_array().unwrap();
        assert!(gpu_rules.iter().all(|r| !r.as_str().unwrap().starts_with("cam")), "{gpu_rules:?}");
    }
}
