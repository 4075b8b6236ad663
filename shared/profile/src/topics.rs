//! Per-topic message counts, sizes, rates, and delivery to the recorder.

use msgs::Topic;
use record::Recording;

use crate::stage::{ms, topic_index};
use crate::stats::Distribution;

/// One topic over the whole run.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicStats {
    /// The topic.
    pub topic: Topic,
    /// Messages recorded.
    pub count: usize,
    /// Size of one message, bytes (every message of a topic has its type's size).
    pub message_bytes: usize,
    /// All its messages, bytes.
    pub total_bytes: u64,
    /// Messages per second over the recording's duration (first to last receive time); None
    /// when that is zero.
    pub rate_hz: Option<f64>,
    /// Bytes per second, likewise.
    pub bytes_per_s: Option<f64>,
    /// From publishing (`stage_end_ns`) to the recorder's receive time (`log_time`), ms.
    pub delivery: Option<Distribution>,
}

/// Every topic of [`Topic::ALL`] (those without messages too), and the recording's duration, ns.
pub(crate) fn topics(rec: &Recording) -> (Vec<TopicStats>, u64) {
    let first = rec.messages.iter().map(|m| m.log_time_ns).min().unwrap_or(0);
    let last = rec.messages.iter().map(|m| m.log_time_ns).max().unwrap_or(0);
    let duration_ns = last.saturating_sub(first);
    let seconds = (duration_ns > 0).then(|| duration_ns as f64 / 1e9);
    let mut delivery: Vec<Vec<f64>> = vec![Vec::new(); Topic::ALL.len()];
    let mut bytes = [0u64; Topic::ALL.len()];
    for m in &rec.messages {
        delivery[topic_index(m.topic)].push(ms(m.log_time_ns.saturating_sub(m.publish_time_ns)));
        bytes[topic_index(m.topic)] += m.data.len() as u64;
    }
    let stats = Topic::ALL
        .into_iter()
        .map(|topic| {
            let i = topic_index(topic);
            let count = delivery[i].len();
            TopicStats {
                topic,
                count,
                message_bytes: msgs::size_of_topic(topic),
                total_bytes: bytes[i],
                rate_hz: seconds.map(|s| count as f64 / s),
                bytes_per_s: seconds.map(|s| bytes[i] as f64 / s),
                delivery: Distribution::of(&delivery[i]),
            }
        })
        .collect();
    (stats, duration_ns)
}
