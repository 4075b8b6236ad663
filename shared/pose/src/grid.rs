//! A uniform grid over a point set for radius-limited neighbour queries.
//!
//! Cells are stored in compressed rows (a counting sort of the points by cell): the owner keeps
//! its points in the grid's cell order, so the points of the three cells adjacent along x are
//! one contiguous range and a query visits 9 ranges of memory that is read in order.

use std::ops::Range;

use math::Vector;

/// Points bucketed into cubic cells of edge `cell`.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    origin: Vector,
    inv_cell: f32,
    dims: [i32; 3],
    /// The points of cell `c` are `starts[c]..starts[c + 1]` in cell order.
    starts: Vec<u32>,
}

impl Grid {
    /// Buckets `points` (the grid covers their bounding box padded by one cell); returns the
    /// grid and the cell order: `order[k]` is the index in `points` of the `k`-th point.
    pub(crate) fn new(points: &[Vector], cell: f32) -> (Self, Vec<u32>) {
        let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
        for p in points {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if points.is_empty() {
            (lo, hi) = (Vector::ZERO, Vector::ZERO);
        }
        let inv_cell = 1.0 / cell;
        let origin = lo - Vector::splat(cell);
        let span = ((hi - origin) * inv_cell).floor() + Vector::splat(2.0);
        let dims = [span.x as i32, span.y as i32, span.z as i32];
        let mut grid = Self { origin, inv_cell, dims, starts: Vec::new() };
        let n_cells = (dims[0] * dims[1] * dims[2]) as usize;
        let cells: Vec<usize> = points.iter().map(|&p| grid.linear(grid.cell_of(p))).collect();
        let mut starts = vec![0u32; n_cells + 1];
        for &c in &cells {
            starts[c + 1] += 1;
        }
        for c in 0..n_cells {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        grid.starts = starts;
        (grid, order)
    }

    #[inline]
    fn cell_of(&self, p: Vector) -> [i32; 3] {
        let c = (p - self.origin) * self.inv_cell;
        [fast_floor(c.x), fast_floor(c.y), fast_floor(c.z)]
    }

    #[inline]
    fn linear(&self, c: [i32; 3]) -> usize {
        ((c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]) as usize
    }

    /// Calls `visit(range)` with the cell-order ranges of the 3 x 3 x 3 cells around `p`: all
    /// points within one cell edge of `p`, and some farther ones.
    #[inline]
    pub(crate) fn for_each_near(&self, p: Vector, mut visit: impl FnMut(Range<usize>)) {
        let c = self.cell_of(p);
        let (x0, x1) = ((c[0] - 1).max(0), (c[0] + 1).min(self.dims[0] - 1));
        if x0 > x1 {
            return;
        }
        for z in (c[2] - 1).max(0)..=(c[2] + 1).min(self.dims[2] - 1) {
            for y in (c[1] - 1).max(0)..=(c[1] + 1).min(self.dims[1] - 1) {
                let row = self.linear([0, y, z]);
                let (a, b) = (self.starts[row + x0 as usize], self.starts[row + x1 as usize + 1]);
                if a < b {
                    visit(a as usize..b as usize);
                }
            }
        }
    }
}

/// `x.floor() as i32` without the libm call that `floor` becomes without SSE 4.1.
#[inline]
pub(crate) fn fast_floor(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x { i - 1 } else { i }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_floor_is_floor() {
        for x in [-2.5f32, -2.0, -0.1, 0.0, 0.3, 1.0, 7.9] {
            assert_eq!(fast_floor(x), x.floor() as i32, "{x}");
        }
    }

    #[test]
    fn finds_every_point_within_one_cell() {
        // Invariant: every point within `cell` of the query is visited, each once.
        let points: Vec<Vector> = (0..500)
            .map(|i| {
                let a = i as f32 * 0.61;
                Vector::new(a.sin() * 0.1, (1.3 * a).cos() * 0.05, (0.7 * a).sin() * 0.2)
            })
            .collect();
        let (grid, order) = Grid::new(&points, 0.02);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert!(sorted.iter().enumerate().all(|(i, &k)| i as u32 == k));
        for q in [Vector::ZERO, Vector::new(0.05, -0.03, 0.1), Vector::new(0.5, 0.5, 0.5)] {
            let mut seen = vec![0u32; points.len()];
            grid.for_each_near(q, |range| range.for_each(|k| seen[order[k] as usize] += 1));
            for (i, p) in points.iter().enumerate() {
                assert!(seen[i] <= 1);
                if (*p - q).length() < 0.02 {
                    assert_eq!(seen[i], 1, "point {i} at {} from {q:?}", (*p - q).length());
                }
            }
        }
    }
}
