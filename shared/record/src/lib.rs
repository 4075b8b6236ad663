//! MCAP recording and reading of runs and scene sets.
//!
//! A [`Recorder`] writes every message of the graph to an MCAP file on its own thread, behind a
//! bounded queue that blocks rather than drops; [`read`] gives a [`Recording`] back, also from a
//! file whose writer was killed; [`write_scene_set`] and [`read_scene_set`] store the camera
//! replay's input; [`compare`] checks a replay against its recording byte for byte.
//!
//! # File layout
//!
//! - **Metadata** record `reorient`: `kind` (`run` or `scene_set`), `schema_version`
//!   (`msgs::SCHEMA_VERSION`) and the caller's key/values. Written first, before any message.
//! - **Lossless channels**, one per `msgs::Topic`: topic `topic.service_name()` (e.g.
//!   `reorient/rgbd_frame`), message encoding `reorient-repr-c`, schema `reorient.msgs.<Type>`
//!   (encoding `reorient-repr-c`, data: a sentence naming the struct, schema version and size).
//!   The payload is exactly `msgs::bytes_of(&msg)`; `log_time` is when the recorder received
//!   it, `publish_time` its stage's end, `sequence` counts per channel from 0.
//! - **Foxglove views** (optional), the Foxglove SDK's schemas in their protobuf encoding (the
//!   schema: the SDK's descriptor set): `/camera/rgb`, `/camera/depth`, `/perception/mask` (RawImage), `/perception/heightmap`
//!   (Grid), `/grasps/pick`, `/grasps/place` (PointCloud, frame `object`), `/sampler/poses`
//!   (PosesInFrame, frame `world`), `/tf` (FrameTransform world -> camera and world -> object),
//!   `/scene` (SceneUpdate, frame `world`: per scene truth, the regenerated scene's table, shelf,
//!   pile and shelf objects with the target highlighted and labelled, and the robot at home) and
//!   `/outcome` and `/robot/motion_plan` (`reorient.Outcome`, `reorient.MotionPlan`: our own
//!   schemas, JSON with a JSON Schema that every message meets). Reading ignores them. The channels and
//!   the conversion are public in [`views`] ([`views::View`], [`views::Views`]): the live
//!   process serves the very same channels and bytes over Foxglove's WebSocket protocol.
//! - zstd chunks, closed after every outcome and at least once a second while messages wait
//!   (so a killed recorder leaves every complete chunk readable), message indexes and the summary.
//!
//! # Example
//!
//! ```
//! use msgs::{Header, PoseBatch, Topic};
//! use record::{Kind, Message, Recorder, RecorderOptions};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.mcap");
//! let options = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
//! let mut recorder = Recorder::create(&path, options).unwrap();
//! let mut batch = msgs::zeroed::<PoseBatch>();
//! batch.header = Header::new(Topic::PoseBatch, 0, 0, 7, 1_000);
//! recorder.record(Message::encode(&*batch, 2_000)).unwrap();
//! let counts = recorder.finish().unwrap();
//! assert_eq!(counts.get(Topic::PoseBatch).written, 1);
//!
//! let run = record::read(&path).unwrap();
//! assert_eq!(run.kind, Kind::Run);
//! assert_eq!(run.of::<PoseBatch>().unwrap()[0].header.seed, 7);
//! ```

mod compare;
mod counts;
mod error;
mod foxglove;
mod layout;
mod message;
mod reader;
mod recorder;
mod scene_set;
mod scene_view;
mod writer;

pub use compare::{
    Difference, EpisodeComparison, TopicDiff, compare, compare_episodes, compare_masked, mask_planning_ms,
    mask_sequence,
};
pub use counts::{Counts, TopicCounts};
pub use error::{Error, Result};
pub use layout::{Kind, MESSAGE_ENCODING, METADATA_NAME, schema_name, schema_text};
pub use message::Message;
pub use reader::{Recording, read};
pub use recorder::{Recorder, RecorderOptions};
pub use scene_set::{SceneSetEntry, entries_of, open_scene_set, read_scene_set, write_scene_set};

/// The Foxglove views of the lossless messages, for any sink: the recorder writes them into
/// the MCAP file, the live process serves them over WebSocket. [`View`](views::View) names a
/// channel (topic, schema, message encoding); [`Views`](views::Views) converts one lossless
/// message (its `msgs::bytes_of`) to the encoded messages of its views.
///
/// ```
/// use foxglove::schemas::RawImage;
/// use msgs::{Header, Outcome, RgbdFrame, Topic};
/// use prost::Message as _;
/// use record::views::{View, Views};
///
/// let mut frame = msgs::zeroed::<RgbdFrame>();
/// frame.header = Header::new(Topic::RgbdFrame, 0, 0, 7, 1_500_000_000);
/// let views = Views::new().convert(Topic::RgbdFrame, msgs::bytes_of(&*frame)).unwrap();
/// let (view, bytes) = &views[0];
/// assert_eq!((view.topic(), view.schema_name(), view.message_encoding()), ("/camera/rgb", "foxglove.RawImage", "protobuf"));
/// let image = RawImage::decode(bytes.as_slice()).unwrap();
/// assert_eq!((image.width, image.height, image.encoding.as_str()), (320, 240, "rgb8"));
///
/// let mut outcome = msgs::zeroed::<Outcome>();
/// outcome.header = Header::new(Topic::Outcome, 0, 0, 7, 1_500_000_000);
/// outcome.auc = f32::NAN;
/// let views = Views::new().convert(Topic::Outcome, msgs::bytes_of(&*outcome)).unwrap();
/// let (view, json) = &views[0];
/// assert_eq!((view.schema_name(), view.message_encoding()), ("reorient.Outcome", "json"));
/// let json: serde_json::Value = serde_json::from_slice(json).unwrap();
/// assert_eq!(json["timestamp"]["sec"], 1);
/// assert!(json["auc"].is_null(), "a figure never measured is null, as the schema allows");
/// assert!(View::of(Topic::TaskPrompt).is_empty());
/// ```
pub mod views {
    pub use crate::foxglove::{JSON, PROTOBUF, SCHEMA_JSON, View, ViewSchema, Views};
}
