//! Suction grasp sampling, as ReorientBot does it (docs/reference.md, section 5).
//!
//! A depth image becomes an organised point cloud ([`point_cloud`]), per-pixel normals from the
//! cross product of neighbour differences ([`normals`]), edges where the Laplacian of the normal
//! image is large or the target's mask ends ([`edge_mask`]), grown by a square dilation
//! ([`dilate`]); the target's pixels that remain are the grasp candidates, each a point and its
//! outward normal, the tool approaching along minus the normal.
//!
//! - [`pick_grasps`]: grasps `eta_1` on the pile object under a segmentation mask (world frame),
//!   from any depth image and its camera.
//! - [`pick_grasps_on_model`]: grasps `eta_1` on an object model at its estimated pile pose,
//!   where the camera's depth confirms it (world frame).
//! - [`place_grasps`]: grasps `eta_2` on the object model rendered alone at its shelf placement
//!   from the pre-place viewpoint ([`place_camera`]), kept when approachable through the open
//!   front of the shelf and stored in the object frame.
//!
//! ```
//! use grasp::{GraspParams, pick_grasps};
//! use math::Vector;
//! use rand_chacha::{ChaCha8Rng, rand_core::SeedableRng};
//! use vision::{CameraModel, Intrinsics};
//! // A flat surface 0.6 m below a downward camera (z = 0.1); the mask a 16 x 12 patch of it.
//! let camera = CameraModel::looking_down(Intrinsics::from_fovy(32, 24, 54f32.to_radians()),
//!     Vector::new(0.5, 0.0, 0.7));
//! let depth = vec![0.6f32; 32 * 24];
//! let mask: Vec<bool> =
//!     (0..32 * 24).map(|i| (8..24).contains(&(i % 32)) && (6..18).contains(&(i / 32))).collect();
//! let params = GraspParams::default().count(8);
//! let grasps = pick_grasps(&depth, &camera, &mask, &params, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
//! assert_eq!(grasps.len(), 8);
//! for g in &grasps {
//!     assert!((g.point.z - 0.1).abs() < 1e-5);
//!     assert!(g.approach().dot(-Vector::Z) > 0.9999); // straight down onto the surface
//! }
//! ```
#![warn(missing_docs)]

mod cloud;
mod edges;
mod sample;

pub use cloud::{normals, point_cloud};
pub use edges::{crease_mask, dilate, edge_mask, mask_of_segment};
pub use sample::{
    DEFAULT_GRASPS, GraspParams, PLACE_APPROACH_MIN_Y, PLACE_VIEW_DISTANCE, PLACE_VIEW_FOVY_DEG,
    PLACE_VIEW_HEIGHT, PLACE_VIEW_WIDTH, SEEN_DEPTH_TOLERANCE_M, pick_grasps, pick_grasps_on_model,
    place_camera, place_grasps,
};

use math::{Pose, Vector};
use serde::{Deserialize, Serialize};
use world::ObjectClass;

/// A suction grasp: the contact point and the outward surface normal there. The tool approaches
/// along -normal (its z axis = -normal). Frame: world for pick grasps, object frame for place
/// grasps.
///
/// Serialised as `{"point": [x, y, z], "normal": [x, y, z]}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Contact point, m.
    #[serde(with = "vector_array")]
    pub point: Vector,
    /// Outward unit surface normal at the contact point.
    #[serde(with = "vector_array")]
    pub normal: Vector,
}

impl Grasp {
    /// `[point xyz, normal xyz]`, the layout of the data set and the feasibility models.
    pub fn to_array(&self) -> [f32; 6] {
        [self.point.x, self.point.y, self.point.z, self.normal.x, self.normal.y, self.normal.z]
    }

    /// The inverse of [`Grasp::to_array`].
    pub fn from_array(a: [f32; 6]) -> Grasp {
        Grasp { point: Vector::new(a[0], a[1], a[2]), normal: Vector::new(a[3], a[4], a[5]) }
    }

    /// The direction the tool moves in to make contact (its z axis): `-normal`.
    pub fn approach(&self) -> Vector {
        -self.normal
    }

    /// The grasp expressed in the frame that `pose` maps from: point and normal carried by
    /// `pose` (e.g. an object-frame place grasp `g.transformed(&placement)` is in the world).
    pub fn transformed(&self, pose: &Pose) -> Grasp {
        Grasp { point: pose.transform_point(self.point), normal: pose.transform_vector(self.normal) }
    }
}

/// Vectors as `[x, y, z]` (the workspace builds glam without its serde feature).
mod vector_array {
    use math::Vector;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Vector, s: S) -> Result<S::Ok, S::Error> {
        v.to_array().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vector, D::Error> {
        <[f32; 3]>::deserialize(d).map(Vector::from_array)
    }
}

/// Why no grasps came out.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum GraspError {
    /// An image-sized buffer does not hold one element per pixel.
    #[error("{buffer} has {got} elements, but the camera's {width} x {height} image needs {expected}")]
    BufferSize {
        /// Which buffer ("depth image", "mask").
        buffer: &'static str,
        /// Elements in the buffer.
        got: usize,
        /// Elements the image calls for.
        expected: usize,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// The mask selects no pixel.
    #[error("the target mask selects none of the image's {pixels} pixels")]
    EmptyMask {
        /// Pixels in the image.
        pixels: usize,
    },
    /// Every masked pixel is an edge, next to one within the dilation, or has no normal.
    #[error(
        "no grasp candidate: of the mask's {mask_pixels} pixels {edge_pixels} are edges (mask border or \
         normal Laplacian above {threshold}) and the rest lie within {dilation} px of one"
    )]
    NoCandidates {
        /// Pixels in the mask.
        mask_pixels: usize,
        /// Masked pixels marked as edges.
        edge_pixels: usize,
        /// The dilation radius, pixels.
        dilation: usize,
        /// The Laplacian threshold.
        threshold: f32,
    },
    /// The model at its estimated pose is nowhere where the camera's depth puts a surface.
    #[error(
        "the {class} model at its estimated pose covers {covered} pixels, none with a return within \
         {tol} m of its own depth",
        tol = SEEN_DEPTH_TOLERANCE_M
    )]
    ModelNotSeen {
        /// The object.
        class: ObjectClass,
        /// Pixels the model covers in the camera's image.
        covered: usize,
    },
    /// The object covers no pixel of the pre-place view.
    #[error("the {class} at ({x:.3}, {y:.3}, {z:.3}) covers no pixel of the pre-place view")]
    NotVisible {
        /// The object.
        class: ObjectClass,
        /// Placement position x, m.
        x: f32,
        /// Placement position y, m.
        y: f32,
        /// Placement position z, m.
        z: f32,
    },
    /// No place-grasp candidate can be approached through the shelf's open front.
    #[error(
        "none of the {candidates} place-grasp candidates on the {class} approaches along +y within 45 deg \
         (through the shelf front)"
    )]
    NotApproachable {
        /// The object.
        class: ObjectClass,
        /// Candidates before the approach filter.
        candidates: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use math::Rotation;

    #[test]
    fn approach_is_minus_normal_and_transform_moves_both() {
        let g = Grasp { point: Vector::new(0.0, -0.02, 0.01), normal: -Vector::Y };
        assert_eq!(g.approach(), Vector::Y);
        let pose = Pose::from_parts(
            Vector::new(1.0, 2.0, 3.0),
            Rotation::from_rotation_z(std::f32::consts::FRAC_PI_2),
        );
        let w = g.transformed(&pose);
        // -y rotated by +90 deg about z is +x.
        assert!((w.normal - Vector::X).length() < 1e-6);
        assert!((w.point - Vector::new(1.02, 2.0, 3.01)).length() < 1e-6);
        let back = w.transformed(&pose.inverse());
        assert!((back.point - g.point).length() < 1e-6 && (back.normal - g.normal).length() < 1e-6);
    }

    #[test]
    fn serialises_as_arrays() {
        let g = Grasp { point: Vector::new(0.5, 0.0, 0.25), normal: Vector::Z };
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(json, r#"{"point":[0.5,0.0,0.25],"normal":[0.0,0.0,1.0]}"#);
        assert_eq!(serde_json::from_str::<Grasp>(&json).unwrap(), g);
    }

    #[test]
    fn errors_name_the_numbers() {
        let e = GraspError::BufferSize { buffer: "mask", got: 10, expected: 12, width: 4, height: 3 };
        assert_eq!(e.to_string(), "mask has 10 elements, but the camera's 4 x 3 image needs 12");
        let e = GraspError::NoCandidates { mask_pixels: 40, edge_pixels: 30, dilation: 2, threshold: 0.5 };
        let s = e.to_string();
        assert!(s.contains("40 pixels") && s.contains("30 are edges"), "{s}");
    }
}
