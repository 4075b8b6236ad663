//! Where things are: table, pile area, camera, shelf and the reorientation area.
//!
//! World frame: z up, robot base at the origin, metres. The numbers follow the ReorientBot
//! setup (docs/reference.md, section 2); where the sources leave a value open the choice is
//! noted.

use math::Vector;
use parry3d::shape::SharedShape;
use vision::{CameraModel, Intrinsics};

use crate::Colour;
use math::Pose;

/// Table top height, m.
pub const TABLE_TOP_Z: f32 = 0.025;
/// Table extent in x (the robot stands at x = 0; the shelf is beside the table at y = 0.7).
pub const TABLE_X: [f32; 2] = [0.15, 0.95];
/// Table extent in y: wide enough for the camera's whole view (|y| < 0.46 at the table) and
/// the reorientation area, short of the shelf (front at y = 0.575).
pub const TABLE_Y: [f32; 2] = [-0.70, 0.50];

/// Centre of the pile's drop square and of the heightmap.
pub const PILE_CENTER: [f32; 2] = [0.5, 0.0];
/// Half the drop square's edge: objects drop uniformly in a 0.4 x 0.4 m square.
pub const PILE_HALF: f32 = 0.2;
/// Height objects are dropped from.
pub const DROP_Z: f32 = 0.5;
/// Bin: inner edge, wall height and thickness.
pub const BIN_INNER: f32 = 0.4;
/// Bin wall height, m.
pub const BIN_HEIGHT: f32 = 0.25;
/// Bin wall thickness, m.
pub const BIN_WALL: f32 = 0.01;

/// Where released objects may be put for the regrasp: x in [0.25, 0.75], y in [-0.55, -0.25].
pub const REORIENT_AREA: [[f32; 2]; 2] = [[0.25, 0.75], [-0.55, -0.25]];

/// Top-down camera position.
pub const CAMERA_EYE: Vector = Vector::new(0.5, 0.0, 0.7);
/// Camera image width, pixels.
pub const CAMERA_WIDTH: u32 = 320;
/// Camera image height, pixels.
pub const CAMERA_HEIGHT: u32 = 240;
/// Vertical field of view, degrees.
pub const CAMERA_FOVY_DEG: f32 = 54.0;

/// The top-down RGB-D camera over the pile.
pub fn pile_camera() -> CameraModel {
    camera_over(CAMERA_EYE)
}

/// The top-down camera moved over `point` on the table, at the same height: a second look
/// where a released object came to rest (the reorientation area is partly out of the pile
/// camera's view).
pub fn camera_over(point: Vector) -> CameraModel {
    CameraModel::looking_down(
        Intrinsics::from_fovy(CAMERA_WIDTH, CAMERA_HEIGHT, CAMERA_FOVY_DEG.to_radians()),
        Vector::new(point.x, point.y, CAMERA_EYE.z),
    )
}

/// A camera in front of the shelf, for pictures of the placement target.
pub fn shelf_camera() -> CameraModel {
    CameraModel::looking_at(
        Intrinsics::from_fovy(CAMERA_WIDTH, CAMERA_HEIGHT, 62f32.to_radians()),
        Vector::new(0.0, -0.35, 0.55),
        Vector::new(0.0, 0.70, 0.45),
        Vector::Z,
    )
}

/// Whether a world point lies over the table (and not fallen below its top).
pub fn over_table(p: Vector) -> bool {
    p.x >= TABLE_X[0]
        && p.x <= TABLE_X[1]
        && p.y >= TABLE_Y[0]
        && p.y <= TABLE_Y[1]
        && p.z > TABLE_TOP_Z - 0.01
}

/// Whether a world point lies in the pile area: over the table and under the learned models'
/// heightmap (the 0.512 m square the camera's pile view is cut to). An object that rolls out of
/// it after the bin is lifted is taken off the table, as ReorientBot drops objects that leave its
/// pile area: outside it, no model sees the object, yet the arm would meet it on the way to the
/// shelf.
pub fn in_pile_area(p: Vector) -> bool {
    over_table(p) && vision::HeightmapGrid::pile().cell_of(p.x, p.y).is_some()
}

/// A fixed piece of the environment: its shape, pose and colour.
#[derive(Clone)]
pub struct StaticPart {
    /// What it is ("table", "floor", "shelf plate").
    pub name: &'static str,
    /// Convex shape.
    pub shape: SharedShape,
    /// World pose.
    pub pose: Pose,
    /// Colour for rendering.
    pub colour: Colour,
}

/// Floor (z = 0) and table: the static scene without the shelf.
pub fn table_and_floor() -> Vec<StaticPart> {
    let (hx, hy) = (0.5 * (TABLE_X[1] - TABLE_X[0]), 0.5 * (TABLE_Y[1] - TABLE_Y[0]));
    vec![
        StaticPart {
            name: "floor",
            shape: SharedShape::cuboid(3.0, 3.0, 0.05),
            pose: Pose::from_translation(Vector::new(0.0, 0.0, -0.05)),
            colour: [90, 90, 95],
        },
        StaticPart {
            name: "table",
            shape: SharedShape::cuboid(hx, hy, 0.5 * TABLE_TOP_Z),
            pose: Pose::from_translation(Vector::new(TABLE_X[0] + hx, TABLE_Y[0] + hy, 0.5 * TABLE_TOP_Z)),
            colour: [160, 130, 95],
        },
    ]
}

/// Everything fixed: floor, table and shelf.
pub fn environment() -> Vec<StaticPart> {
    let mut parts = table_and_floor();
    parts.extend(crate::shelf::shelf_parts());
    parts
}
