//! The names this crate puts in an MCAP file: encodings, schemas, the metadata record, kinds.

use std::fmt;

use msgs::Topic;

/// Message and schema encoding of the lossless channels: the bytes of a msgs `#[repr(C)]` struct.
pub const MESSAGE_ENCODING: &str = "reorient-repr-c";

/// Name of the metadata record that marks a file as ours.
pub const METADATA_NAME: &str = "reorient";

/// What a recording holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Every message of a launched graph (`reorient launch --record`).
    Run,
    /// Frames, prompts and scene truths for replay and benchmarks (`reorient scenes`).
    SceneSet,
}

impl Kind {
    /// The metadata value: `"run"` or `"scene_set"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Run => "run",
            Kind::SceneSet => "scene_set",
        }
    }

    /// The kind a metadata value names, if any.
    pub fn parse(s: &str) -> Option<Kind> {
        [Kind::Run, Kind::SceneSet].into_iter().find(|k| k.as_str() == s)
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Schema name of a topic's lossless channel, after its msgs type: `reorient.msgs.RgbdFrame`.
pub fn schema_name(topic: Topic) -> &'static str {
    match topic {
        Topic::RgbdFrame => "reorient.msgs.RgbdFrame",
        Topic::TaskPrompt => "reorient.msgs.TaskPrompt",
        Topic::SceneTruth => "reorient.msgs.SceneTruth",
        Topic::SceneTask => "reorient.msgs.SceneTask",
        Topic::GraspSet => "reorient.msgs.GraspSet",
        Topic::PoseBatch => "reorient.msgs.PoseBatch",
        Topic::Outcome => "reorient.msgs.Outcome",
        Topic::MotionPlan => "reorient.msgs.MotionPlan",
        Topic::Execution => "reorient.msgs.Execution",
        Topic::Observation => "reorient.msgs.Observation",
    }
}

/// Schema data of a lossless channel. There is no machine-readable schema language for a
/// `#[repr(C)]` layout, so it says in words where the layout is defined and how big it is: a
/// reader of another build can tell at a glance whether the bytes are what it expects.
pub fn schema_text(topic: Topic) -> String {
    format!(
        "{}: the #[repr(C)] struct msgs::{} of msgs schema version {}, {} bytes, little-endian; \
         it starts with msgs::Header",
        topic.service_name(),
        schema_name(topic).trim_start_matches("reorient.msgs."),
        msgs::SCHEMA_VERSION,
        msgs::size_of_topic(topic),
    )
}

/// Index of a topic in `Topic::ALL`, for per-topic arrays.
pub(crate) fn index(topic: Topic) -> usize {
    topic.index()
}

/// The topic of a lossless channel, from its MCAP topic and encoding.
pub(crate) fn lossless_topic(channel_topic: &str, encoding: &str) -> Option<Topic> {
    (encoding == MESSAGE_ENCODING)
        .then(|| Topic::ALL.into_iter().find(|t| t.service_name() == channel_topic))
        .flatten()
}
