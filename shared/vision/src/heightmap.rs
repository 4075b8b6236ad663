//! The orthographic heightmap over the pile, computed from any depth image.
//!
//! Every valid depth pixel is back-projected to a world point; the point falls into the grid cell
//! under it and the cell keeps the highest point: `h(i, j) = clamp(max z - base_z, 0, max_height)`.
//! Cells that no pixel reaches stay `NaN`, so a consumer can tell "unobserved" from "table".
//!
//! Grid layout matches the top-down camera image: row 0 is the far edge (largest world x) and
//! column 0 the left edge (largest world y), so a heightmap looks like an orthographic version of
//! the RGB image.

use crate::{CameraModel, VisionError};
use serde::{Deserialize, Serialize};

/// Where the heightmap lies in the world and how finely it samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeightmapGrid {
    /// World (x, y) of the grid centre, metres.
    pub center: [f32; 2],
    /// Number of rows (along world -x).
    pub rows: usize,
    /// Number of columns (along world -y).
    pub cols: usize,
    /// Cell edge length, metres.
    pub resolution: f32,
    /// Height zero: the table top, world z in metres.
    pub base_z: f32,
    /// Heights are clamped to `[0, max_height]` metres.
    pub max_height: f32,
}

impl HeightmapGrid {
    /// The grid the learned models use: 128 x 128 cells of 4 mm (0.512 m square) centred on the
    /// pile at (0.5, 0.0), heights 0 to 0.5 m above the table top (z = 0.025).
    pub fn pile() -> Self {
        Self { center: [0.5, 0.0], rows: 128, cols: 128, resolution: 0.004, base_z: 0.025, max_height: 0.5 }
    }

    /// World (x, y) of the centre of cell `(row, col)`.
    pub fn cell_center(&self, row: usize, col: usize) -> [f32; 2] {
        let x_max = self.center[0] + 0.5 * self.rows as f32 * self.resolution;
        let y_max = self.center[1] + 0.5 * self.cols as f32 * self.resolution;
        [x_max - (row as f32 + 0.5) * self.resolution, y_max - (col as f32 + 0.5) * self.resolution]
    }

    /// The cell under world (x, y), or `None` outside the grid.
    #[inline]
    pub fn cell_of(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let x_max = self.center[0] + 0.5 * self.rows as f32 * self.resolution;
        let y_max = self.center[1] + 0.5 * self.cols as f32 * self.resolution;
        let r = (x_max - x) / self.resolution;
        let c = (y_max - y) / self.resolution;
        (r >= 0.0 && c >= 0.0 && (r as usize) < self.rows && (c as usize) < self.cols)
            .then_some((r as usize, c as usize))
    }

    fn validate(&self) -> Result<(), VisionError> {
        if self.rows == 0 || self.cols == 0 {
            return Err(VisionError::Grid(format!("{} x {} cells", self.rows, self.cols)));
        }
        if !(self.resolution > 0.0 && self.resolution.is_finite()) {
            return Err(VisionError::Grid(format!("resolution {} m", self.resolution)));
        }
        if self.max_height.is_nan() || self.max_height <= 0.0 {
            return Err(VisionError::Grid(format!("max_height {} m", self.max_height)));
        }
        Ok(())
    }
}

/// Heights above the table per cell, row-major; `NaN` where no depth pixel landed.
#[derive(Clone, Debug, PartialEq)]
pub struct Heightmap {
    /// The grid these heights sample.
    pub grid: HeightmapGrid,
    /// `rows * cols` heights in metres, row-major.
    pub heights: Vec<f32>,
    /// Number of cells that received at least one point.
    pub observed_cells: usize,
}

impl Heightmap {
    /// Height of cell `(row, col)` (`NaN` when unobserved).
    pub fn at(&self, row: usize, col: usize) -> f32 {
        self.heights[row * self.grid.cols + col]
    }
}

/// Builds the heightmap from a z-depth image (metres along the optical axis, row-major,
/// `width * height` values). Pixels whose depth is not finite or not positive carry no
/// measurement and are skipped.
pub fn heightmap_from_depth(
    depth: &[f32],
    camera: &CameraModel,
    grid: &HeightmapGrid,
) -> Result<Heightmap, VisionError> {
    grid.validate()?;
    let k = &camera.intrinsics;
    if depth.len() != k.pixel_count() {
        return Err(VisionError::DepthSize {
            got: depth.len(),
            expected: k.pixel_count(),
            width: k.width,
            height: k.height,
        });
    }
    let mut heights = vec![f32::NAN; grid.rows * grid.cols];
    let width = k.width as usize;
    for (idx, &d) in depth.iter().enumerate() {
        if !(d.is_finite() && d > 0.0) {
            continue;
        }
        let p = camera.unproject((idx % width) as u32, (idx / width) as u32, d);
        if let Some((r, c)) = grid.cell_of(p.x, p.y) {
            let h = (p.z - grid.base_z).clamp(0.0, grid.max_height);
            let cell = &mut heights[r * grid.cols + c];
            if cell.is_nan() || *cell < h {
                *cell = h;
            }
        }
    }
    let observed_cells = heights.iter().filter(|h| !h.is_nan()).count();
    Ok(Heightmap { grid: *grid, heights, observed_cells })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Intrinsics;
    use math::Vector;

    fn camera() -> CameraModel {
        CameraModel::looking_down(
            Intrinsics::from_fovy(320, 240, 54f32.to_radians()),
            Vector::new(0.5, 0.0, 0.7),
        )
    }

    #[test]
    fn cell_centre_and_lookup_agree() {
        let g = HeightmapGrid::pile();
        for (r, c) in [(0, 0), (127, 127), (64, 3), (5, 100)] {
            let [x, y] = g.cell_center(r, c);
            assert_eq!(g.cell_of(x, y), Some((r, c)));
        }
        // Row 0 is the far (+x) edge, column 0 the left (+y) edge.
        let [x0, y0] = g.cell_center(0, 0);
        assert!(x0 > 0.75 && y0 > 0.25);
        assert_eq!(g.cell_of(0.5 + 0.26, 0.0), None);
    }

    #[test]
    fn flat_table_is_zero_everywhere_and_fully_observed() {
        let cam = camera();
        let depth = vec![0.7 - 0.025; cam.intrinsics.pixel_count()];
        let map = heightmap_from_depth(&depth, &cam, &HeightmapGrid::pile()).unwrap();
        // 2.9 mm pixels at the table are finer than the 4 mm cells: every cell is observed.
        assert_eq!(map.observed_cells, 128 * 128);
        assert!(map.heights.iter().all(|h| h.abs() < 1e-5));
    }

    #[test]
    fn invalid_depth_is_skipped_and_sizes_checked() {
        let cam = camera();
        let depth = vec![f32::NAN; cam.intrinsics.pixel_count()];
        let map = heightmap_from_depth(&depth, &cam, &HeightmapGrid::pile()).unwrap();
        assert_eq!(map.observed_cells, 0);
        let err = heightmap_from_depth(&[0.5; 10], &cam, &HeightmapGrid::pile()).unwrap_err();
        assert!(matches!(err, VisionError::DepthSize { got: 10, expected: 76800, .. }));
        let bad = HeightmapGrid { resolution: 0.0, ..HeightmapGrid::pile() };
        assert!(heightmap_from_depth(&depth, &cam, &bad).is_err());
    }

    #[test]
    fn heights_clamp_to_range() {
        let cam = camera();
        // 0.69 m deep: 1 cm above the floor, below the table top -> clamped to 0.
        let depth = vec![0.69; cam.intrinsics.pixel_count()];
        let map = heightmap_from_depth(&depth, &cam, &HeightmapGrid::pile()).unwrap();
        assert!(map.heights.iter().all(|&h| h == 0.0));
    }
}
