//! The wire contract of the process graph (the README's architecture section and
//! docs/design.md): one `#[repr(C)]`, fixed-size, pointer-free type per topic, so a publisher
//! writes a message in place into loaned shared memory and every subscriber reads the same
//! bytes.
//!
//! Every message starts with a [`Header`]: the schema version, the topic, the episode id, a
//! sequence number, the seed of anything random, and the timestamps the latency analysis needs
//! (capture time carried from the camera; this stage's start and end), all on the shared
//! monotonic clock in nanoseconds. A subscriber calls [`Header::check`] on every message: another
//! schema version or topic is an error naming both, never a silent misread.
//!
//! Sizes are the world's (320 x 240 camera, 128 x 128 heightmap) and the models' (Phi 301 x 64,
//! 40 samples); they are compile-time constants here and checked against the libraries in tests.
//!
//! Main types: [`Topic`] and [`SCHEMA_VERSION`]; one message per topic, [`RgbdFrame`],
//! [`TaskPrompt`], [`SceneTruth`], [`SceneTask`], [`GraspSet`], [`PoseBatch`] and [`Outcome`].

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Bumped whenever any type here changes layout or meaning.
pub const SCHEMA_VERSION: u32 = 1;

pub const FRAME_WIDTH: usize = 320;
pub const FRAME_HEIGHT: usize = 240;
pub const FRAME_PIXELS: usize = FRAME_WIDTH * FRAME_HEIGHT;
pub const HEIGHTMAP_CELLS: usize = 128 * 128;
pub const PHI_LEN: usize = 301 * 64;
/// Longest prompt or reason text, bytes of UTF-8.
pub const TEXT_BYTES: usize = 256;
/// Most grasps of each kind in a [`GraspSet`].
pub const MAX_GRASPS: usize = 64;
/// Most poses in a [`PoseBatch`] (the sampler's 40 samples).
pub const MAX_POSES: usize = 40;
/// Most segments (paths and suction events) in a [`MotionPlan`].
pub const MAX_SEGMENTS: usize = 16;
/// Most joint waypoints in a [`MotionPlan`], over all its paths.
pub const MAX_WAYPOINTS: usize = 1024;

/// The graph's topics, in pipeline order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Topic {
    RgbdFrame = 1,
    TaskPrompt = 2,
    SceneTruth = 3,
    SceneTask = 4,
    GraspSet = 5,
    PoseBatch = 6,
    Outcome = 7,
    MotionPlan = 8,
    Execution = 9,
    Observation = 10,
}

impl Topic {
    pub const ALL: [Topic; 10] = [
        Topic::RgbdFrame,
        Topic::TaskPrompt,
        Topic::SceneTruth,
        Topic::SceneTask,
        Topic::GraspSet,
        Topic::PoseBatch,
        Topic::Outcome,
        Topic::MotionPlan,
        Topic::Execution,
        Topic::Observation,
    ];

    /// Position in [`Topic::ALL`], for per-topic arrays (the ids count from 1 in that order).
    pub fn index(self) -> usize {
        self as usize - 1
    }

    /// The name launch files and command lines use: the service name without `reorient/`.
    pub fn name(self) -> &'static str {
        self.service_name().trim_start_matches("reorient/")
    }

    /// The topic named `name` (as [`Topic::name`] gives it).
    pub fn by_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The iceoryx2 service name (and MCAP channel topic).
    pub fn service_name(self) -> &'static str {
        match self {
            Topic::RgbdFrame => "reorient/rgbd_frame",
            Topic::TaskPrompt => "reorient/task_prompt",
            Topic::SceneTruth => "reorient/scene_truth",
            Topic::SceneTask => "reorient/scene_task",
            Topic::GraspSet => "reorient/grasp_set",
            Topic::PoseBatch => "reorient/pose_batch",
            Topic::Outcome => "reorient/outcome",
            Topic::MotionPlan => "reorient/motion_plan",
            Topic::Execution => "reorient/execution",
            Topic::Observation => "reorient/observation",
        }
    }

    pub fn from_id(id: u32) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| *t as u32 == id)
    }
}

/// What a message could not be taken for.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MsgError {
    #[error("{topic}: message has schema version {got}, this build speaks version {expected}")]
    Version { topic: &'static str, got: u32, expected: u32 },
    #[error("{topic}: message header says topic id {got} ({name})")]
    WrongTopic { topic: &'static str, got: u32, name: &'static str },
    #[error("{what}: {len} bytes of text, at most {max} fit")]
    TextTooLong { what: &'static str, len: usize, max: usize },
    #[error("{what}: {len} items, at most {max} fit")]
    TooMany { what: &'static str, len: usize, max: usize },
    #[error("{topic}: {got} bytes, a message of this schema is {expected}")]
    Size { topic: &'static str, got: usize, expected: usize },
    #[error("{what}: the text is not UTF-8")]
    NotUtf8 { what: &'static str },
}

/// A message type for which all-zero bytes are a valid value (plain numbers and arrays of
/// them, no references, no enums with gaps), so a loaned sample can be zeroed in place and
/// then filled field by field without ever building the message on the stack.
///
/// # Safety
/// Implement only for `#[repr(C)]` types whose every field is an integer, a float, or an
/// array or struct of those.
pub unsafe trait Zeroable {}

// SAFETY: each type below holds only integers, floats and arrays / structs of them.
unsafe impl Zeroable for Header {}
unsafe impl Zeroable for Text {}
unsafe impl Zeroable for RgbdFrame {}
unsafe impl Zeroable for TaskPrompt {}
unsafe impl Zeroable for SceneTruth {}
unsafe impl Zeroable for SceneTask {}
unsafe impl Zeroable for GraspSet {}
unsafe impl Zeroable for PoseBatch {}
unsafe impl Zeroable for Outcome {}
unsafe impl Zeroable for MotionPlan {}
unsafe impl Zeroable for Execution {}
unsafe impl Zeroable for Observation {}

/// The common header of every message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct Header {
    pub schema: u32,
    /// [`Topic`] as u32.
    pub topic: u32,
    pub episode: u64,
    pub sequence: u64,
    /// Seed of anything random this stage does.
    pub seed: u64,
    /// When the camera captured the frame this message derives from, ns.
    pub capture_ns: u64,
    /// This stage's start and end, ns.
    pub stage_start_ns: u64,
    pub stage_end_ns: u64,
}

impl Header {
    pub fn new(topic: Topic, episode: u64, sequence: u64, seed: u64, capture_ns: u64) -> Self {
        Header {
            schema: SCHEMA_VERSION,
            topic: topic as u32,
            episode,
            sequence,
            seed,
            capture_ns,
            stage_start_ns: 0,
            stage_end_ns: 0,
        }
    }

    /// The schema version is this build's and the topic is `expected`.
    pub fn check(&self, expected: Topic) -> Result<(), MsgError> {
        let topic = expected.service_name();
        if self.schema != SCHEMA_VERSION {
            return Err(MsgError::Version { topic, got: self.schema, expected: SCHEMA_VERSION });
        }
        if self.topic != expected as u32 {
            let name = Topic::from_id(self.topic).map_or("unknown", Topic::service_name);
            return Err(MsgError::WrongTopic { topic, got: self.topic, name });
        }
        Ok(())
    }
}

/// UTF-8 text in a fixed buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct Text {
    pub len: u32,
    pub bytes: [u8; TEXT_BYTES],
}

impl Text {
    pub const EMPTY: Text = Text { len: 0, bytes: [0; TEXT_BYTES] };

    pub fn new(what: &'static str, s: &str) -> Result<Text, MsgError> {
        if s.len() > TEXT_BYTES {
            return Err(MsgError::TextTooLong { what, len: s.len(), max: TEXT_BYTES });
        }
        let mut t = Text::EMPTY;
        t.bytes[..s.len()].copy_from_slice(s.as_bytes());
        t.len = s.len() as u32;
        Ok(t)
    }

    pub fn as_str(&self, what: &'static str) -> Result<&str, MsgError> {
        let n = (self.len as usize).min(TEXT_BYTES);
        std::str::from_utf8(&self.bytes[..n]).map_err(|_| MsgError::NotUtf8 { what })
    }

    /// The text with invalid UTF-8 replaced (for display, where refusing it helps nobody).
    pub fn lossy(&self) -> std::borrow::Cow<'_, str> {
        let n = (self.len as usize).min(TEXT_BYTES);
        String::from_utf8_lossy(&self.bytes[..n])
    }
}

/// `rgbd_frame`: what the camera saw (537 KB; write it in place).
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct RgbdFrame {
    pub header: Header,
    /// fx, fy, cx, cy.
    pub intrinsics: [f32; 4],
    /// Camera to world: x y z qx qy qz qw.
    pub camera_pose: [f32; 7],
    pub _pad: u32,
    /// Interleaved RGB, row-major.
    pub rgb: [u8; 3 * FRAME_PIXELS],
    /// z-depth, m; 0 = no return.
    pub depth: [f32; FRAME_PIXELS],
}

/// `task_prompt`: the sentence, and the shelf map the robot is given (shelf objects' classes
/// and poses: the shelf is a mapped fixture outside the camera's view).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct TaskPrompt {
    pub header: Header,
    pub prompt: Text,
    pub shelf_count: u32,
    pub shelf_class: [i32; 8],
    pub shelf_pose: [[f32; 7]; 8],
}

/// `scene_truth`: the simulator's scene, for the executor and the recorder only.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct SceneTruth {
    pub header: Header,
    /// The scene regenerates bit for bit from its seed (`scene::Scene::generate`).
    pub scene_seed: u64,
    pub task_index: u32,
    pub _pad: u32,
}

/// `scene_task`: perception's answer.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct SceneTask {
    pub header: Header,
    /// Catalogue index of the target, -1 for "no target" (see `reason`).
    pub target_class: i32,
    pub confidence: f32,
    /// 0 bottom, 1 middle, 2 top.
    pub level: u32,
    /// 0 front, 1 back, 2 left, 3 right.
    pub face: u32,
    pub has_placement: u32,
    pub placement: [f32; 7],
    /// The estimated pile pose of the target.
    pub object_pose: [f32; 7],
    pub reason: Text,
    pub heightmap: [f32; HEIGHTMAP_CELLS],
    pub mask: [u8; FRAME_PIXELS],
    pub phi: [f32; PHI_LEN],
}

/// `grasp_set`: object-frame grasps (point xyz, outward normal xyz).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct GraspSet {
    pub header: Header,
    pub pick_count: u32,
    pub place_count: u32,
    pub pick: [[f32; 6]; MAX_GRASPS],
    pub place: [[f32; 6]; MAX_GRASPS],
}

impl GraspSet {
    pub fn picks(&self) -> &[[f32; 6]] {
        &self.pick[..(self.pick_count as usize).min(MAX_GRASPS)]
    }

    pub fn places(&self) -> &[[f32; 6]] {
        &self.place[..(self.place_count as usize).min(MAX_GRASPS)]
    }
}

/// `pose_batch`: the sampler's poses, best first, with their feasibility scores.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct PoseBatch {
    pub header: Header,
    pub count: u32,
    pub _pad: u32,
    pub poses: [[f32; 7]; MAX_POSES],
    pub m1: [f32; MAX_POSES],
    pub m2: [f32; MAX_POSES],
}

impl PoseBatch {
    pub fn poses(&self) -> &[[f32; 7]] {
        &self.poses[..(self.count as usize).min(MAX_POSES)]
    }
}

/// `outcome`: what the executor measured.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct Outcome {
    pub header: Header,
    pub needs_reorientation: u8,
    pub reorient_success: u8,
    pub place_success: u8,
    pub success: u8,
    pub candidates_tried: u32,
    pub planning_ms: f64,
    pub auc: f32,
    pub facing_error_deg: f32,
    /// Failure name (`episode::Failure::name`), empty on success.
    pub failure: Text,
    /// Reorientations executed; more than one when the object was picked up again from a
    /// settle no regrasp served (`episode::MAX_REORIENTATIONS`).
    pub reorientations: u32,
}

/// What a [`MotionPlan`] asks of the world (`MotionPlan::request`).
pub mod request {
    /// Execute the plan's segments.
    pub const EXECUTE: u32 = 1;
    /// Wait, the arm still, until the scene is at rest.
    pub const SETTLE: u32 = 2;
    /// A frame from a camera looking straight down from `eye` (answered on `observation`).
    pub const LOOK: u32 = 3;
    /// Judge the target's pose (the robot's last move was the placement).
    pub const JUDGE: u32 = 4;
    /// The episode is over; the robot's account is in the message (the world publishes the
    /// outcome).
    pub const FINISH: u32 = 5;
}

/// Kinds of a [`MotionPlan`] segment (`MotionPlan::segments[i][0]`).
pub mod segment {
    /// Follow the joint waypoints `[first, first + count)`.
    pub const PATH: u32 = 1;
    /// Suction on.
    pub const SUCTION_ON: u32 = 2;
    /// Suction off (release).
    pub const SUCTION_OFF: u32 = 3;
}

/// `motion_plan`: the robot's request to the world, numbered by `step` within the episode: a
/// motion plan to execute (joint paths with suction on and off), a wait for rest, a frame, a
/// judgement, or the end of the episode with the robot's account of it.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct MotionPlan {
    pub header: Header,
    pub step: u32,
    /// One of [`request`].
    pub request: u32,
    pub segment_count: u32,
    pub waypoint_count: u32,
    /// Per segment: kind ([`segment`]), first waypoint, waypoint count.
    pub segments: [[u32; 3]; MAX_SEGMENTS],
    /// Joint configurations, rad.
    pub waypoints: [[f32; 7]; MAX_WAYPOINTS],
    /// [`request::LOOK`]: the camera's eye, world m.
    pub eye: [f32; 3],
    /// [`request::FINISH`]: the robot's account.
    pub needs_reorientation: u8,
    pub reorient_success: u8,
    pub _pad: [u8; 2],
    pub candidates_tried: u32,
    pub reorientations: u32,
    /// Frame capture to the first executable plan, ms (NaN: none).
    pub planning_ms: f64,
    /// Why the robot stopped (`episode::Failure::name`), empty when it placed the object.
    pub failure: Text,
    /// What else the robot has to say (perception's reason for no target, ...).
    pub note: Text,
}

impl MotionPlan {
    pub fn segments(&self) -> &[[u32; 3]] {
        &self.segments[..(self.segment_count as usize).min(MAX_SEGMENTS)]
    }

    pub fn waypoints(&self) -> &[[f32; 7]] {
        &self.waypoints[..(self.waypoint_count as usize).min(MAX_WAYPOINTS)]
    }
}

/// [`Execution::status`] values.
pub mod status {
    /// Done as asked.
    pub const DONE: u32 = 0;
    /// Done, and the episode failed doing it (`failure` names how: an outcome).
    pub const FAILED: u32 = 1;
    /// Not done: the world cannot serve the request (`failure` says why).
    pub const REFUSED: u32 = 2;
}

/// `execution`: the world's answer to a `motion_plan` step (a frame is answered on
/// `observation` instead).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
pub struct Execution {
    pub header: Header,
    pub step: u32,
    /// One of [`status`].
    pub status: u32,
    /// The arm's configuration afterwards, rad (its encoders).
    pub joints: [f32; 7],
    /// [`request::JUDGE`]: the judgement.
    pub judged: u8,
    pub place_success: u8,
    pub success: u8,
    pub _pad: u8,
    pub auc: f32,
    pub facing_error_deg: f32,
    pub final_pose: [f32; 7],
    pub failure: Text,
}

/// `observation`: a frame the robot asked for (`motion_plan` step `step`); like
/// [`RgbdFrame`], RGB and depth only.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct Observation {
    pub header: Header,
    pub step: u32,
    pub _pad0: u32,
    pub intrinsics: [f32; 4],
    pub camera_pose: [f32; 7],
    pub _pad: u32,
    pub rgb: [u8; 3 * FRAME_PIXELS],
    pub depth: [f32; FRAME_PIXELS],
}

/// The bytes of a message as they lie in shared memory (and in a recording).
pub fn bytes_of<T: Zeroable>(msg: &T) -> &[u8] {
    // SAFETY: `T: Zeroable` types are `#[repr(C)]` plain numbers without hidden padding (the
    // layout tests below check every message), so every byte is initialised.
    unsafe { std::slice::from_raw_parts((msg as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// A message decoded from its bytes (a recording's payload), checked: the size must be the
/// type's and the header's schema version and topic must be `topic`'s. Heap-allocated, because
/// frames are 537 KB.
pub fn from_bytes<T: Zeroable + Message>(bytes: &[u8]) -> Result<Box<T>, MsgError> {
    check_bytes::<T>(bytes)?;
    let size = std::mem::size_of::<T>();
    let layout = std::alloc::Layout::new::<T>();
    // SAFETY: the layout is T's and non-zero-sized; all-zero bytes and then any bytes are a valid
    // `T` (`Zeroable`: integers and floats only); the copy covers exactly `size` bytes.
    let msg = unsafe {
        let ptr = std::alloc::alloc_zeroed(layout).cast::<T>();
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), ptr.cast::<u8>(), size);
        Box::from_raw(ptr)
    };
    Ok(msg)
}

/// The header of the message in `bytes`, once its size is `T`'s and its schema version and
/// topic are `T`'s: what [`from_bytes`] and [`copy_checked`] require.
pub fn check_bytes<T: Zeroable + Message>(bytes: &[u8]) -> Result<Header, MsgError> {
    let size = std::mem::size_of::<T>();
    if bytes.len() != size {
        return Err(MsgError::Size { topic: T::TOPIC.service_name(), got: bytes.len(), expected: size });
    }
    let header = header_of(bytes)?;
    header.check(T::TOPIC)?;
    Ok(header)
}

/// Overwrites `dst` (e.g. a loaned sample in shared memory) with the message in `bytes`, which
/// [`check_bytes`] has accepted. Bytes of another length leave `dst` as it was.
pub fn copy_checked<T: Zeroable + Message>(dst: &mut T, bytes: &[u8]) {
    let size = std::mem::size_of::<T>();
    if bytes.len() != size {
        return;
    }
    // SAFETY: `dst` is a valid, exclusively borrowed `T` of `size` bytes; any bytes are a valid
    // `T` (`Zeroable`: integers and floats only); source and destination cannot overlap, as
    // `dst` is borrowed mutably while `bytes` is borrowed.
    unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), (dst as *mut T).cast::<u8>(), size) };
}

/// A zeroed message on the heap (for building one outside shared memory, e.g. in tests).
pub fn zeroed<T: Zeroable>() -> Box<T> {
    let layout = std::alloc::Layout::new::<T>();
    // SAFETY: as in `from_bytes`: all-zero bytes are a valid `T`.
    unsafe {
        let ptr = std::alloc::alloc_zeroed(layout).cast::<T>();
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(ptr)
    }
}

/// A topic's message type.
pub trait Message: Zeroable {
    const TOPIC: Topic;
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! message {
    ($t:ty, $topic:expr) => {
        impl Message for $t {
            const TOPIC: Topic = $topic;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    };
}

message!(RgbdFrame, Topic::RgbdFrame);
message!(TaskPrompt, Topic::TaskPrompt);
message!(SceneTruth, Topic::SceneTruth);
message!(SceneTask, Topic::SceneTask);
message!(GraspSet, Topic::GraspSet);
message!(PoseBatch, Topic::PoseBatch);
message!(Outcome, Topic::Outcome);
message!(MotionPlan, Topic::MotionPlan);
message!(Execution, Topic::Execution);
message!(Observation, Topic::Observation);

/// The header at the start of any message's bytes (every message begins with one).
pub fn header_of(bytes: &[u8]) -> Result<Header, MsgError> {
    let size = std::mem::size_of::<Header>();
    if bytes.len() < size {
        return Err(MsgError::Size { topic: "header", got: bytes.len(), expected: size });
    }
    let mut h = Header::new(Topic::RgbdFrame, 0, 0, 0, 0);
    // SAFETY: Header is repr(C) integers only; exactly its size is copied.
    unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut h as *mut Header).cast::<u8>(), size) };
    Ok(h)
}

/// Size in bytes of `topic`'s message.
pub fn size_of_topic(topic: Topic) -> usize {
    use std::mem::size_of;
    match topic {
        Topic::RgbdFrame => size_of::<RgbdFrame>(),
        Topic::TaskPrompt => size_of::<TaskPrompt>(),
        Topic::SceneTruth => size_of::<SceneTruth>(),
        Topic::SceneTask => size_of::<SceneTask>(),
        Topic::GraspSet => size_of::<GraspSet>(),
        Topic::PoseBatch => size_of::<PoseBatch>(),
        Topic::Outcome => size_of::<Outcome>(),
        Topic::MotionPlan => size_of::<MotionPlan>(),
        Topic::Execution => size_of::<Execution>(),
        Topic::Observation => size_of::<Observation>(),
    }
}

/// Copies `items` into a fixed array, or says how many fit.
pub fn fill<T: Copy, const N: usize>(
    what: &'static str,
    out: &mut [T; N],
    items: &[T],
) -> Result<u32, MsgError> {
    if items.len() > N {
        return Err(MsgError::TooMany { what, len: items.len(), max: N });
    }
    out[..items.len()].copy_from_slice(items);
    Ok(items.len() as u32)
}

#[cfg(test)]
mod tests {
    use std::mem::{align_of, size_of};

    use super::*;

    #[test]
    fn layouts_have_no_hidden_padding() {
        // Every field is laid out where the sum of the preceding fields puts it: the bytes on
        // the wire are exactly the fields, so a recording can be decoded by layout alone.
        assert_eq!(size_of::<Header>(), 4 + 4 + 6 * 8);
        assert_eq!(size_of::<Text>(), 4 + TEXT_BYTES);
        assert_eq!(size_of::<RgbdFrame>(), 56 + 16 + 28 + 4 + 3 * FRAME_PIXELS + 4 * FRAME_PIXELS);
        assert_eq!(size_of::<SceneTruth>(), 56 + 16);
        assert_eq!(
            size_of::<MotionPlan>(),
            56 + 16 + MAX_SEGMENTS * 12 + MAX_WAYPOINTS * 28 + 12 + 4 + 8 + 8 + 2 * (4 + TEXT_BYTES)
        );
        assert_eq!(size_of::<Execution>(), 56 + 8 + 28 + 4 + 8 + 28 + 4 + TEXT_BYTES);
        assert_eq!(size_of::<Observation>(), 56 + 8 + 16 + 28 + 4 + 3 * FRAME_PIXELS + 4 * FRAME_PIXELS);
        assert_eq!(size_of::<GraspSet>(), 56 + 8 + 2 * MAX_GRASPS * 24);
        assert_eq!(size_of::<PoseBatch>(), 56 + 8 + MAX_POSES * 28 + 2 * MAX_POSES * 4);
        assert_eq!(
            size_of::<SceneTask>(),
            56 + 4 * 5 + 28 + 28 + 4 + TEXT_BYTES + 4 * HEIGHTMAP_CELLS + FRAME_PIXELS + 4 * PHI_LEN
        );
        assert_eq!(size_of::<Outcome>(), 56 + 4 + 4 + 8 + 4 + 4 + 4 + TEXT_BYTES + 4);
        assert_eq!(size_of::<TaskPrompt>(), 56 + 4 + TEXT_BYTES + 4 + 8 * 4 + 8 * 28);
        assert_eq!(align_of::<RgbdFrame>(), 8);
    }

    #[test]
    fn header_checks_version_and_topic() {
        let h = Header::new(Topic::PoseBatch, 3, 9, 42, 1_000);
        assert_eq!(h.check(Topic::PoseBatch), Ok(()));
        let err = h.check(Topic::GraspSet).expect_err("wrong topic").to_string();
        assert!(err.contains("reorient/grasp_set") && err.contains("reorient/pose_batch"), "{err}");
        let old = Header { schema: 0, ..h };
        let err = old.check(Topic::PoseBatch).expect_err("old schema").to_string();
        assert!(err.contains("schema version 0") && err.contains("version 1"), "{err}");
    }

    #[test]
    fn text_round_trips_and_refuses_what_does_not_fit() {
        let t = Text::new("prompt", "reorient the sugar box to face right").expect("fits");
        assert_eq!(t.as_str("prompt"), Ok("reorient the sugar box to face right"));
        let long = "x".repeat(TEXT_BYTES + 1);
        assert_eq!(
            Text::new("prompt", &long),
            Err(MsgError::TextTooLong { what: "prompt", len: TEXT_BYTES + 1, max: TEXT_BYTES })
        );
        let mut bad = Text::EMPTY;
        bad.bytes[0] = 0xff;
        bad.len = 1;
        assert!(bad.as_str("reason").is_err());
    }

    #[test]
    fn fill_counts_and_bounds() {
        let mut g = GraspSet {
            header: Header::new(Topic::GraspSet, 0, 0, 0, 0),
            pick_count: 0,
            place_count: 0,
            pick: [[0.0; 6]; MAX_GRASPS],
            place: [[0.0; 6]; MAX_GRASPS],
        };
        g.pick_count = fill("pick grasps", &mut g.pick, &[[1.0; 6]; 3]).expect("fits");
        assert_eq!(g.picks().len(), 3);
        assert!(fill("pick grasps", &mut g.pick, &vec![[0.0; 6]; MAX_GRASPS + 1]).is_err());
    }

    #[test]
    fn every_message_is_an_iceoryx2_payload() {
        // Compiles only if each type implements the trait iceoryx2 requires of a payload.
        fn is<T: ZeroCopySend>() {}
        is::<Header>();
        is::<RgbdFrame>();
        is::<TaskPrompt>();
        is::<SceneTruth>();
        is::<SceneTask>();
        is::<GraspSet>();
        is::<PoseBatch>();
        is::<Outcome>();
        is::<MotionPlan>();
        is::<Execution>();
        is::<Observation>();
    }

    #[test]
    fn bytes_round_trip_and_are_checked() {
        let mut b = zeroed::<PoseBatch>();
        b.header = Header::new(Topic::PoseBatch, 7, 1, 5, 99);
        b.count = 2;
        b.poses[1] = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0];
        let bytes = bytes_of(&*b).to_vec();
        assert_eq!(bytes.len(), size_of_topic(Topic::PoseBatch));
        let back = from_bytes::<PoseBatch>(&bytes).expect("round trip");
        assert_eq!(back.poses(), b.poses());
        assert_eq!(header_of(&bytes).expect("header").episode, 7);
        let err = from_bytes::<PoseBatch>(&bytes[1..]).expect_err("short").to_string();
        assert!(err.contains("reorient/pose_batch"), "{err}");
        assert!(matches!(from_bytes::<GraspSet>(&bytes), Err(MsgError::Size { .. })));
        let mut old = bytes.clone();
        old[0] = 0;
        assert!(matches!(from_bytes::<PoseBatch>(&old), Err(MsgError::Version { got: 0, .. })));
    }

    #[test]
    fn topics_have_unique_ids_and_names() {
        for (i, a) in Topic::ALL.iter().enumerate() {
            assert_eq!(Topic::from_id(*a as u32), Some(*a));
            assert_eq!(a.index(), i, "index is the position in Topic::ALL");
            assert_eq!(Topic::by_name(a.name()), Some(*a));
            for b in &Topic::ALL[i + 1..] {
                assert_ne!(a.service_name(), b.service_name());
            }
        }
    }
}
