//! Between the wire types of `msgs` and the library types: cameras, poses, prompts, shelf maps.
//! Everything read off the wire is checked (a finite pose with a unit quaternion, a catalogue
//! class index, counts within their arrays) and refused with the field named.

use math::{Pose, Vector, pose_to_array, quat_from_xyzw};
use vision::{CameraModel, Intrinsics};
use world::{ObjectClass, PlacedObject};

use crate::PipelineError;

/// A pose array `x y z qx qy qz qw` as a pose; `what` names the field in the error.
pub fn pose_of(a: &[f32; 7], what: &'static str) -> Result<Pose, PipelineError> {
    let bad = || PipelineError::Field { field: what, problem: format!("{a:?} is not a pose") };
    if !a.iter().all(|v| v.is_finite()) {
        return Err(bad());
    }
    let q = [a[3], a[4], a[5], a[6]];
    let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(bad());
    }
    let r = quat_from_xyzw(q).ok_or_else(bad)?;
    Ok(Pose::from_parts(Vector::new(a[0], a[1], a[2]), r))
}

/// The camera of a frame message (the frame's size is the wire contract's).
pub fn camera_of(frame: &msgs::RgbdFrame) -> Result<CameraModel, PipelineError> {
    camera_from(&frame.intrinsics, &frame.camera_pose, ["rgbd_frame.intrinsics", "rgbd_frame.camera_pose"])
}

/// The camera of a frame the robot asked for.
pub fn camera_of_observation(o: &msgs::Observation) -> Result<CameraModel, PipelineError> {
    camera_from(&o.intrinsics, &o.camera_pose, ["observation.intrinsics", "observation.camera_pose"])
}

/// `fields`: the intrinsics' and the pose's names, for errors.
fn camera_from(
    intrinsics: &[f32; 4],
    camera_pose: &[f32; 7],
    fields: [&'static str; 2],
) -> Result<CameraModel, PipelineError> {
    let [fx, fy, cx, cy] = *intrinsics;
    if !(fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite()) {
        return Err(PipelineError::Field {
            field: fields[0],
            problem: format!("{intrinsics:?} is not a pinhole camera"),
        });
    }
    let intrinsics =
        Intrinsics { width: msgs::FRAME_WIDTH as u32, height: msgs::FRAME_HEIGHT as u32, fx, fy, cx, cy };
    Ok(CameraModel { intrinsics, camera_to_world: pose_of(camera_pose, fields[1])? })
}

/// A camera as a frame-carrying message's fields: intrinsics `fx fy cx cy` and pose; refused
/// unless its image is the wire contract's size.
pub fn camera_fields(camera: &CameraModel) -> Result<([f32; 4], [f32; 7]), PipelineError> {
    let i = camera.intrinsics;
    if i.width as usize != msgs::FRAME_WIDTH || i.height as usize != msgs::FRAME_HEIGHT {
        return Err(PipelineError::Field {
            field: "camera",
            problem: format!(
                "{}x{} pixels; the wire contract carries {}x{}",
                i.width,
                i.height,
                msgs::FRAME_WIDTH,
                msgs::FRAME_HEIGHT
            ),
        });
    }
    Ok(([i.fx, i.fy, i.cx, i.cy], pose_to_array(&camera.camera_to_world)))
}

/// Writes `camera` into a frame message's camera fields.
pub fn set_camera(frame: &mut msgs::RgbdFrame, camera: &CameraModel) -> Result<(), PipelineError> {
    (frame.intrinsics, frame.camera_pose) = camera_fields(camera)?;
    Ok(())
}

/// A class from its catalogue index on the wire.
pub fn class_of(index: i32, what: &'static str) -> Result<ObjectClass, PipelineError> {
    usize::try_from(index).ok().and_then(|i| ObjectClass::ALL.get(i).copied()).ok_or_else(|| {
        PipelineError::Field {
            field: what,
            problem: format!("{index} is not a catalogue index (0..{})", ObjectClass::ALL.len()),
        }
    })
}

/// Fills a task prompt: the sentence and the shelf map.
pub fn fill_prompt(
    msg: &mut msgs::TaskPrompt,
    prompt: &str,
    shelf: &[PlacedObject],
) -> Result<(), PipelineError> {
    msg.prompt = msgs::Text::new("task_prompt.prompt", prompt)?;
    let classes: Vec<i32> = shelf.iter().map(|o| o.class.index() as i32).collect();
    let poses: Vec<[f32; 7]> = shelf.iter().map(|o| pose_to_array(&o.pose)).collect();
    msg.shelf_count = msgs::fill("task_prompt.shelf_class", &mut msg.shelf_class, &classes)?;
    msgs::fill("task_prompt.shelf_pose", &mut msg.shelf_pose, &poses)?;
    Ok(())
}

/// The shelf map of a task prompt.
pub fn shelf_of(msg: &msgs::TaskPrompt) -> Result<Vec<PlacedObject>, PipelineError> {
    let n = msg.shelf_count as usize;
    if n > msg.shelf_class.len() {
        return Err(PipelineError::Field {
            field: "task_prompt.shelf_count",
            problem: format!("{n} objects, at most {} fit", msg.shelf_class.len()),
        });
    }
    (0..n)
        .map(|i| {
            Ok(PlacedObject {
                class: class_of(msg.shelf_class[i], "task_prompt.shelf_class")?,
                pose: pose_of(&msg.shelf_pose[i], "task_prompt.shelf_pose")?,
            })
        })
        .collect()
}

/// `s` cut to fit a wire text (at a character boundary), for reasons that are reports, not data.
pub fn text_lossy(s: &str) -> msgs::Text {
    let mut end = s.len().min(msgs::TEXT_BYTES);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    msgs::Text::new("text", &s[..end]).unwrap_or(msgs::Text::EMPTY)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cameras_and_shelves_round_trip() {
        let cam = world::layout::pile_camera();
        let mut f = msgs::zeroed::<msgs::RgbdFrame>();
        set_camera(&mut f, &cam).expect("wire size");
        let back = camera_of(&f).expect("valid");
        assert_eq!(back.intrinsics, cam.intrinsics);
        assert!((back.camera_to_world.translation - cam.camera_to_world.translation).length() < 1e-6);

        let shelf = vec![PlacedObject { class: ObjectClass::SugarBox, pose: Pose::IDENTITY }];
        let mut p = msgs::zeroed::<msgs::TaskPrompt>();
        fill_prompt(&mut p, "put the sugar box on the top shelf", &shelf).expect("fits");
        let objects = shelf_of(&p).expect("valid");
        assert_eq!(objects.len(), 1);
        assert_eq!(objects[0].class, ObjectClass::SugarBox);
    }

    #[test]
    fn bad_fields_are_named() {
        let f = msgs::zeroed::<msgs::RgbdFrame>();
        let err = camera_of(&f).expect_err("zero intrinsics").to_string();
        assert!(err.contains("rgbd_frame.intrinsics"), "{err}");
        let err = pose_of(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0], "pose_batch.poses").expect_err("not unit");
        assert!(err.to_string().contains("pose_batch.poses"));
        assert!(class_of(99, "scene_task.target_class").is_err());
        let mut p = msgs::zeroed::<msgs::TaskPrompt>();
        p.shelf_count = 1;
        p.shelf_class[0] = -3;
        let err = shelf_of(&p).expect_err("bad class").to_string();
        assert!(err.contains("task_prompt.shelf_class") && err.contains("-3"), "{err}");
    }

    #[test]
    fn long_reasons_are_cut_at_a_character() {
        let s = "é".repeat(200);
        let t = text_lossy(&s);
        assert!(t.as_str("reason").expect("utf-8").len() <= msgs::TEXT_BYTES);
    }
}
