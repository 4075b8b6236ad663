//! An object at a pose: what a pile, a shelf and a belief are made of.

use math::{Pose, quat_to_xyzw};
use serde_json::{Value, json};

use crate::catalogue::ObjectClass;

/// An object and where it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacedObject {
    /// Which object.
    pub class: ObjectClass,
    /// Its pose in the world.
    pub pose: Pose,
}

/// `{"position": [x, y, z], "quaternion": [x, y, z, w]}`.
pub fn pose_json(pose: &Pose) -> Value {
    json!({ "position": pose.translation.to_array(), "quaternion": quat_to_xyzw(pose.rotation) })
}
