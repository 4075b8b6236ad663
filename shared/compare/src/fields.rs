//! Which field of a message a byte offset falls in: one table per topic, built with
//! `std::mem::offset_of!` over the `msgs` structs, header fields included, so that a
//! difference `record::compare` finds at a byte offset can be named (`header.seed`,
//! `success`, `poses[3][2]`, `failure.bytes[5]`).

use std::mem::{offset_of, size_of};

use msgs::{
    Execution, FRAME_PIXELS, GraspSet, HEIGHTMAP_CELLS, Header, MAX_GRASPS, MAX_POSES, MAX_SEGMENTS,
    MAX_WAYPOINTS, MotionPlan, Observation, Outcome, PHI_LEN, PoseBatch, RgbdFrame, SceneTask, SceneTruth,
    TEXT_BYTES, TaskPrompt, Text, Topic,
};

/// One field of a message: where it lies and how its elements are laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Its name within the message, nested ones dotted (`header.stage_end_ns`).
    pub name: &'static str,
    /// Its first byte.
    pub offset: usize,
    /// Its bytes.
    pub size: usize,
    /// One element's bytes (its whole size for a scalar).
    pub elem: usize,
    /// Elements per row of a two-dimensional array; 0 otherwise.
    pub cols: usize,
}

fn scalar<T>(name: &'static str, offset: usize) -> Field {
    Field { name, offset, size: size_of::<T>(), elem: size_of::<T>(), cols: 0 }
}

fn array<E, const N: usize>(name: &'static str, offset: usize) -> Field {
    Field { name, offset, size: size_of::<[E; N]>(), elem: size_of::<E>(), cols: 0 }
}

fn matrix<E, const C: usize, const R: usize>(name: &'static str, offset: usize) -> Field {
    Field { name, offset, size: size_of::<[[E; C]; R]>(), elem: size_of::<E>(), cols: C }
}

/// The header's fields, at the header's offset `at` in its message.
fn header(at: usize) -> [Field; 8] {
    [
        scalar::<u32>("header.schema", at + offset_of!(Header, schema)),
        scalar::<u32>("header.topic", at + offset_of!(Header, topic)),
        scalar::<u64>("header.episode", at + offset_of!(Header, episode)),
        scalar::<u64>("header.sequence", at + offset_of!(Header, sequence)),
        scalar::<u64>("header.seed", at + offset_of!(Header, seed)),
        scalar::<u64>("header.capture_ns", at + offset_of!(Header, capture_ns)),
        scalar::<u64>("header.stage_start_ns", at + offset_of!(Header, stage_start_ns)),
        scalar::<u64>("header.stage_end_ns", at + offset_of!(Header, stage_end_ns)),
    ]
}

/// A [`Text`]'s two fields, named `len` and `bytes` after its own.
fn text(len: &'static str, bytes: &'static str, at: usize) -> [Field; 2] {
    [
        scalar::<u32>(len, at + offset_of!(Text, len)),
        array::<u8, TEXT_BYTES>(bytes, at + offset_of!(Text, bytes)),
    ]
}

/// Every field of `topic`'s message, in memory order.
pub fn fields(topic: Topic) -> Vec<Field> {
    macro_rules! at {
        ($t:ty, $f:ident) => {
            offset_of!($t, $f)
        };
    }
    let mut f: Vec<Field> = match topic {
        Topic::RgbdFrame => [
            header(at!(RgbdFrame, header)).to_vec(),
            vec![
                array::<f32, 4>("intrinsics", at!(RgbdFrame, intrinsics)),
                array::<f32, 7>("camera_pose", at!(RgbdFrame, camera_pose)),
                scalar::<u32>("_pad", at!(RgbdFrame, _pad)),
                array::<u8, { 3 * FRAME_PIXELS }>("rgb", at!(RgbdFrame, rgb)),
                array::<f32, FRAME_PIXELS>("depth", at!(RgbdFrame, depth)),
            ],
        ]
        .concat(),
        Topic::TaskPrompt => [
            header(at!(TaskPrompt, header)).to_vec(),
            text("prompt.len", "prompt.bytes", at!(TaskPrompt, prompt)).to_vec(),
            vec![
                scalar::<u32>("shelf_count", at!(TaskPrompt, shelf_count)),
                array::<i32, 8>("shelf_class", at!(TaskPrompt, shelf_class)),
                matrix::<f32, 7, 8>("shelf_pose", at!(TaskPrompt, shelf_pose)),
            ],
        ]
        .concat(),
        Topic::SceneTruth => [
            header(at!(SceneTruth, header)).to_vec(),
            vec![
                scalar::<u64>("scene_seed", at!(SceneTruth, scene_seed)),
                scalar::<u32>("task_index", at!(SceneTruth, task_index)),
                scalar::<u32>("_pad", at!(SceneTruth, _pad)),
            ],
        ]
        .concat(),
        Topic::SceneTask => [
            header(at!(SceneTask, header)).to_vec(),
            vec![
                scalar::<i32>("target_class", at!(SceneTask, target_class)),
                scalar::<f32>("confidence", at!(SceneTask, confidence)),
                scalar::<u32>("level", at!(SceneTask, level)),
                scalar::<u32>("face", at!(SceneTask, face)),
                scalar::<u32>("has_placement", at!(SceneTask, has_placement)),
                array::<f32, 7>("placement", at!(SceneTask, placement)),
                array::<f32, 7>("object_pose", at!(SceneTask, object_pose)),
            ],
            text("reason.len", "reason.bytes", at!(SceneTask, reason)).to_vec(),
            vec![
                array::<f32, HEIGHTMAP_CELLS>("heightmap", at!(SceneTask, heightmap)),
                array::<u8, FRAME_PIXELS>("mask", at!(SceneTask, mask)),
                array::<f32, PHI_LEN>("phi", at!(SceneTask, phi)),
            ],
        ]
        .concat(),
        Topic::GraspSet => [
            header(at!(GraspSet, header)).to_vec(),
            vec![
                scalar::<u32>("pick_count", at!(GraspSet, pick_count)),
                scalar::<u32>("place_count", at!(GraspSet, place_count)),
                matrix::<f32, 6, MAX_GRASPS>("pick", at!(GraspSet, pick)),
                matrix::<f32, 6, MAX_GRASPS>("place", at!(GraspSet, place)),
            ],
        ]
        .concat(),
        Topic::PoseBatch => [
            header(at!(PoseBatch, header)).to_vec(),
            vec![
                scalar::<u32>("count", at!(PoseBatch, count)),
                scalar::<u32>("_pad", at!(PoseBatch, _pad)),
                matrix::<f32, 7, MAX_POSES>("poses", at!(PoseBatch, poses)),
                array::<f32, MAX_POSES>("m1", at!(PoseBatch, m1)),
                array::<f32, MAX_POSES>("m2", at!(PoseBatch, m2)),
            ],
        ]
        .concat(),
        Topic::Outcome => [
            header(at!(Outcome, header)).to_vec(),
            vec![
                scalar::<u8>("needs_reorientation", at!(Outcome, needs_reorientation)),
                scalar::<u8>("reorient_success", at!(Outcome, reorient_success)),
                scalar::<u8>("place_success", at!(Outcome, place_success)),
                scalar::<u8>("success", at!(Outcome, success)),
                scalar::<u32>("candidates_tried", at!(Outcome, candidates_tried)),
                scalar::<f64>("planning_ms", at!(Outcome, planning_ms)),
                scalar::<f32>("auc", at!(Outcome, auc)),
                scalar::<f32>("facing_error_deg", at!(Outcome, facing_error_deg)),
            ],
            text("failure.len", "failure.bytes", at!(Outcome, failure)).to_vec(),
            vec![scalar::<u32>("reorientations", at!(Outcome, reorientations))],
        ]
        .concat(),
        Topic::MotionPlan => [
            header(at!(MotionPlan, header)).to_vec(),
            vec![
                scalar::<u32>("step", at!(MotionPlan, step)),
                scalar::<u32>("request", at!(MotionPlan, request)),
                scalar::<u32>("segment_count", at!(MotionPlan, segment_count)),
                scalar::<u32>("waypoint_count", at!(MotionPlan, waypoint_count)),
                matrix::<u32, 3, MAX_SEGMENTS>("segments", at!(MotionPlan, segments)),
                matrix::<f32, 7, MAX_WAYPOINTS>("waypoints", at!(MotionPlan, waypoints)),
                array::<f32, 3>("eye", at!(MotionPlan, eye)),
                scalar::<u8>("needs_reorientation", at!(MotionPlan, needs_reorientation)),
                scalar::<u8>("reorient_success", at!(MotionPlan, reorient_success)),
                array::<u8, 2>("_pad", at!(MotionPlan, _pad)),
                scalar::<u32>("candidates_tried", at!(MotionPlan, candidates_tried)),
                scalar::<u32>("reorientations", at!(MotionPlan, reorientations)),
                scalar::<f64>("planning_ms", at!(MotionPlan, planning_ms)),
            ],
            text("failure.len", "failure.bytes", at!(MotionPlan, failure)).to_vec(),
            text("note.len", "note.bytes", at!(MotionPlan, note)).to_vec(),
        ]
        .concat(),
        Topic::Execution => [
            header(at!(Execution, header)).to_vec(),
            vec![
                scalar::<u32>("step", at!(Execution, step)),
                scalar::<u32>("status", at!(Execution, status)),
                array::<f32, 7>("joints", at!(Execution, joints)),
                scalar::<u8>("judged", at!(Execution, judged)),
                scalar::<u8>("place_success", at!(Execution, place_success)),
                scalar::<u8>("success", at!(Execution, success)),
                scalar::<u8>("_pad", at!(Execution, _pad)),
                scalar::<f32>("auc", at!(Execution, auc)),
                scalar::<f32>("facing_error_deg", at!(Execution, facing_error_deg)),
                array::<f32, 7>("final_pose", at!(Execution, final_pose)),
            ],
            text("failure.len", "failure.bytes", at!(Execution, failure)).to_vec(),
        ]
        .concat(),
        Topic::Observation => [
            header(at!(Observation, header)).to_vec(),
            vec![
                scalar::<u32>("step", at!(Observation, step)),
                scalar::<u32>("_pad0", at!(Observation, _pad0)),
                array::<f32, 4>("intrinsics", at!(Observation, intrinsics)),
                array::<f32, 7>("camera_pose", at!(Observation, camera_pose)),
                scalar::<u32>("_pad", at!(Observation, _pad)),
                array::<u8, { 3 * FRAME_PIXELS }>("rgb", at!(Observation, rgb)),
                array::<f32, FRAME_PIXELS>("depth", at!(Observation, depth)),
            ],
        ]
        .concat(),
    };
    f.sort_by_key(|f| f.offset);
    f
}

/// The field holding byte `offset` of a `topic` message, with the element's index for an
/// array (`rgb[1234]`, `poses[3][2]`); None past the message's fields.
pub fn field_at(topic: Topic, offset: usize) -> Option<String> {
    let f = fields(topic).into_iter().find(|f| (f.offset..f.offset + f.size).contains(&offset))?;
    let i = (offset - f.offset) / f.elem.max(1);
    Some(match (f.elem < f.size, f.cols) {
        (false, _) => f.name.to_string(),
        (true, 0) => format!("{}[{i}]", f.name),
        (true, cols) => format!("{}[{}][{}]", f.name, i / cols, i % cols),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_tile_every_message() {
        // Each field starts where the one before it ends, and the last ends with the message:
        // the table misses no field and gives each its true size.
        for topic in Topic::ALL {
            let fields = fields(topic);
            let mut end = 0;
            for f in &fields {
                assert_eq!(f.offset, end, "{topic:?}: {} starts at {} after {end}", f.name, f.offset);
                assert_eq!(f.size % f.elem, 0, "{topic:?}: {}", f.name);
                end = f.offset + f.size;
            }
            assert_eq!(end, msgs::size_of_topic(topic), "{topic:?}");
            assert_eq!(field_at(topic, end), None);
        }
    }

    #[test]
    fn offsets_name_fields_and_elements() {
        let success = offset_of!(Outcome, success);
        assert_eq!(field_at(Topic::Outcome, success).as_deref(), Some("success"));
        let planning = offset_of!(Outcome, planning_ms);
        assert_eq!(field_at(Topic::Outcome, planning + 7).as_deref(), Some("planning_ms"));
        let failure = offset_of!(Outcome, failure) + offset_of!(Text, bytes);
        assert_eq!(field_at(Topic::Outcome, failure + 5).as_deref(), Some("failure.bytes[5]"));
        let seed = offset_of!(Header, seed);
        assert_eq!(field_at(Topic::GraspSet, seed + 3).as_deref(), Some("header.seed"));
        let end = offset_of!(PoseBatch, header) + offset_of!(Header, stage_end_ns);
        assert_eq!(field_at(Topic::PoseBatch, end).as_deref(), Some("header.stage_end_ns"));
        // Pose 3, component 2: element 3 * 7 + 2 of the f32s.
        let poses = offset_of!(PoseBatch, poses) + (3 * 7 + 2) * 4 + 1;
        assert_eq!(field_at(Topic::PoseBatch, poses).as_deref(), Some("poses[3][2]"));
        let rgb = offset_of!(RgbdFrame, rgb) + 1234;
        assert_eq!(field_at(Topic::RgbdFrame, rgb).as_deref(), Some("rgb[1234]"));
        let task = offset_of!(SceneTruth, task_index);
        assert_eq!(field_at(Topic::SceneTruth, task).as_deref(), Some("task_index"));
    }
}
