//! Camera models and the geometry perception derives from depth images.
//!
//! Nothing here knows how an image was made: [`heightmap_from_depth`] works on any depth image
//! with its [`CameraModel`], rendered or real.
//!
//! - [`Intrinsics`]: pinhole parameters, pixel rays and projection.
//! - [`CameraModel`]: intrinsics plus the camera-to-world pose (OpenCV camera frame: x right,
//!   y down, z along the optical axis).
//! - [`HeightmapGrid`] and [`heightmap_from_depth`]: the orthographic height grid over the pile.
//! - [`smooth_depth`]: an edge-keeping mean for a real camera's depth noise.
//!
//! ```
//! use vision::{CameraModel, HeightmapGrid, Intrinsics, heightmap_from_depth};
//! use math::Vector;
//! let camera = CameraModel::looking_down(Intrinsics::from_fovy(32, 24, 54f32.to_radians()),
//!     Vector::new(0.5, 0.0, 0.7));
//! // A flat floor 0.675 m below the camera: every pixel has that depth.
//! let depth = vec![0.675f32; 32 * 24];
//! let grid = HeightmapGrid { rows: 8, cols: 8, ..HeightmapGrid::pile() };
//! let map = heightmap_from_depth(&depth, &camera, &grid).unwrap();
//! assert!(map.heights.iter().all(|h| h.is_nan() || h.abs() < 1e-4));
//! ```
#![warn(missing_docs)]

mod camera;
mod heightmap;
mod smooth;

pub use camera::{CameraModel, Intrinsics};
pub use heightmap::{Heightmap, HeightmapGrid, heightmap_from_depth};
pub use smooth::smooth_depth;

/// What can go wrong turning images into geometry.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum VisionError {
    /// The depth buffer does not hold `width * height` pixels.
    #[error("depth image has {got} pixels, the camera's intrinsics say {width} x {height} = {expected}")]
    DepthSize {
        /// Pixels in the buffer.
        got: usize,
        /// Pixels the intrinsics call for.
        expected: usize,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A grid with no cells or a non-positive resolution.
    #[error("heightmap grid is invalid: {0}")]
    Grid(String),
}
