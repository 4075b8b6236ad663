//! Comparing two recordings byte for byte, ignoring when things happened: the check behind
//! `reorient replay --verify`.
//!
//! Copies of both messages get their header timestamps (`capture_ns`, `stage_start_ns`,
//! `stage_end_ns`) zeroed, then pass through the caller's mask, then are compared. Everything
//! else counts: episode, sequence and seed in the header, and every byte of the body. A body
//! field that depends on timing is the caller's to mask; [`mask_planning_ms`] masks the one the
//! graph has (`Outcome.planning_ms`), e.g. `compare_masked(&a, &b, &Topic::ALL, &mask_planning_ms)`.

use std::fmt;
use std::mem::{offset_of, size_of};

use msgs::{Header, Outcome, Topic};

use crate::Recording;

/// How one topic differs between two recordings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicDiff {
    pub topic: Topic,
    /// Messages of the topic in each recording.
    pub count_a: usize,
    pub count_b: usize,
    /// Indices (within the topic) at which the messages differ or one recording has none.
    pub differing: usize,
    /// The first such index.
    pub first: Option<Difference>,
}

/// Where two messages first differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Difference {
    /// Position among the topic's messages.
    pub index: usize,
    /// The message's episode (recording a's, or b's where a has none).
    pub episode: u64,
    /// First differing byte; `None` when only one recording has a message at `index`.
    pub offset: Option<usize>,
}

impl fmt::Display for TopicDiff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} vs {} messages, {} differ",
            self.topic.service_name(),
            self.count_a,
            self.count_b,
            self.differing
        )?;
        let Some(d) = self.first else { return Ok(()) };
        write!(f, "; first at index {} (episode {})", d.index, d.episode)?;
        match d.offset {
            Some(o) if o < size_of::<Header>() => write!(f, ", header byte {o}"),
            Some(o) => write!(f, ", byte {o}"),
            None => write!(f, ", present in one recording only"),
        }
    }
}

/// The topics among `topics` whose messages differ (timestamps aside); empty when they agree.
pub fn compare(a: &Recording, b: &Recording, topics: &[Topic]) -> Vec<TopicDiff> {
    compare_masked(a, b, topics, &|_, _| {})
}

/// [`compare`], with `mask(topic, bytes)` applied to each message copy before comparing, to
/// blank body fields that depend on timing.
pub fn compare_masked(
    a: &Recording,
    b: &Recording,
    topics: &[Topic],
    mask: &dyn Fn(Topic, &mut [u8]),
) -> Vec<TopicDiff> {
    topics.iter().filter_map(|&topic| compare_topic(a, b, topic, mask)).collect()
}

/// A mask for [`compare_masked`] that blanks the wall-clock planning time: `Outcome.planning_ms`
/// and the robot's account of it, `MotionPlan.planning_ms`.
pub fn mask_planning_ms(topic: Topic, bytes: &mut [u8]) {
    match topic {
        Topic::Outcome => zero(bytes, offset_of!(Outcome, planning_ms), size_of::<f64>()),
        Topic::MotionPlan => zero(bytes, offset_of!(msgs::MotionPlan, planning_ms), size_of::<f64>()),
        _ => {}
    }
}

/// A mask for [`compare_masked`] that blanks the header's sequence number: for a run whose
/// processes were restarted (a restarted publisher numbers from 0 again), compared with a
/// replay that was not.
pub fn mask_sequence(_: Topic, bytes: &mut [u8]) {
    zero(bytes, offset_of!(Header, sequence), size_of::<u64>());
}

/// What [`compare_episodes`] found.
#[derive(Clone, Debug)]
pub struct EpisodeComparison {
    /// The topics whose messages differ (empty: identical).
    pub differences: Vec<TopicDiff>,
    /// `a` and `b` restricted to the compared episodes.
    pub a: Recording,
    pub b: Recording,
    /// Whether the header sequence was masked too.
    pub sequence_masked: bool,
}

/// Compares the messages of `episodes` in `a` and `b` on `topics`, as `reorient replay
/// --verify` does: header timestamps and `Outcome.planning_ms` masked, and the header sequence
/// too when either recording holds messages of other episodes (cut short by a restart, whose
/// publisher numbered from 0 again, or by the recorder's death).
pub fn compare_episodes(
    a: &Recording,
    b: &Recording,
    topics: &[Topic],
    episodes: &[u64],
) -> EpisodeComparison {
    let outside = |r: &Recording| {
        r.messages.iter().any(|m| msgs::header_of(&m.data).is_ok_and(|h| !episodes.contains(&h.episode)))
    };
    let sequence_masked = outside(a) || outside(b);
    let keep = |e: u64| episodes.contains(&e);
    let (a, b) = (a.only_episodes(keep), b.only_episodes(keep));
    let mask = |topic: Topic, bytes: &mut [u8]| {
        mask_planning_ms(topic, bytes);
        if sequence_masked {
            mask_sequence(topic, bytes);
        }
    };
    let differences = compare_masked(&a, &b, topics, &mask);
    EpisodeComparison { differences, a, b, sequence_masked }
}

fn compare_topic(
    a: &Recording,
    b: &Recording,
    topic: Topic,
    mask: &dyn Fn(Topic, &mut [u8]),
) -> Option<TopicDiff> {
    let (xs, ys): (Vec<_>, Vec<_>) = (a.by_topic(topic).collect(), b.by_topic(topic).collect());
    let normalised = |data: &[u8]| {
        let mut copy = data.to_vec();
        for offset in [
            offset_of!(Header, capture_ns),
            offset_of!(Header, stage_start_ns),
            offset_of!(Header, stage_end_ns),
        ] {
            zero(&mut copy, offset, size_of::<u64>());
        }
        mask(topic, &mut copy);
        copy
    };
    let episode = |data: &[u8]| msgs::header_of(data).map_or(0, |h| h.episode);
    let mut diff = TopicDiff { topic, count_a: xs.len(), count_b: ys.len(), differing: 0, first: None };
    for index in 0..xs.len().max(ys.len()) {
        let found = match (xs.get(index), ys.get(index)) {
            (Some(x), Some(y)) => {
                let (x, y) = (normalised(&x.data), normalised(&y.data));
                let offset = x.iter().zip(&y).position(|(p, q)| p != q);
                // Equal prefixes of unequal lengths differ where the shorter one ends.
                let offset = offset.or((x.len() != y.len()).then(|| x.len().min(y.len())));
                offset.map(|o| Difference { index, episode: episode(&x), offset: Some(o) })
            }
            (Some(only), None) | (None, Some(only)) => {
                Some(Difference { index, episode: episode(&only.data), offset: None })
            }
            (None, None) => None,
        };
        if let Some(d) = found {
            diff.differing += 1;
            diff.first.get_or_insert(d);
        }
    }
    (diff.differing > 0).then_some(diff)
}

/// Zeroes `len` bytes at `offset`, as far as the message reaches.
fn zero(bytes: &mut [u8], offset: usize, len: usize) {
    let end = (offset + len).min(bytes.len());
    if let Some(field) = bytes.get_mut(offset..end) {
        field.fill(0);
    }
}
