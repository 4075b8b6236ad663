//! Masks: the target's pixels, edges of the normal image and their dilation.

use math::Vector;

/// The pixels whose segment id is `segment`.
pub fn mask_of_segment(segmentation: &[u16], segment: u16) -> Vec<bool> {
    segmentation.iter().map(|&s| s == segment).collect()
}

/// Laplacian of the normal image (4-neighbour, per component): `|4 n(p) - sum of n(q)| > threshold`
/// marks an edge. Pixels outside `mask` never count as edges, but a masked pixel next to an
/// unmasked or invalid one (zero normal, or outside the image) is an edge, and so is a masked
/// pixel without a normal.
///
/// # Panics
///
/// When `normals` or `mask` does not hold `width * height` elements.
pub fn edge_mask(
    normals: &[Vector],
    mask: &[bool],
    width: usize,
    height: usize,
    threshold: f32,
) -> Vec<bool> {
    let n = width * height;
    assert_eq!(normals.len(), n, "normal image of {} pixels is not {width} x {height}", normals.len());
    assert_eq!(mask.len(), n, "mask of {} pixels is not {width} x {height}", mask.len());
    let usable = |j: usize| mask[j] && normals[j] != Vector::ZERO;
    let mut edges = vec![false; n];
    for v in 0..height {
        for u in 0..width {
            let i = v * width + u;
            if !mask[i] {
                continue;
            }
            if normals[i] == Vector::ZERO {
                edges[i] = true;
                continue;
            }
            let neighbours = [
                (u > 0).then(|| i - 1),
                (u + 1 < width).then_some(i + 1),
                (v > 0).then(|| i - width),
                (v + 1 < height).then_some(i + width),
            ];
            let mut laplacian = 4.0 * normals[i];
            let mut edge = false;
            for q in neighbours {
                match q {
                    Some(j) if usable(j) => laplacian -= normals[j],
                    _ => {
                        edge = true;
                        break;
                    }
                }
            }
            // A NaN Laplacian (or threshold) counts as an edge too.
            let magnitude = laplacian.length();
            edges[i] = edge || magnitude > threshold || magnitude.is_nan() || threshold.is_nan();
        }
    }
    edges
}

/// Binary dilation with a `(2 radius + 1) x (2 radius + 1)` square: a pixel is set when any pixel
/// within `radius` rows and `radius` columns of it is (the image ends at its border).
///
/// Creases: masked pixels whose normals `stride` pixels to either side (along a row or a
/// column) turn by more than `max_turn_deg` from each other. On smoothed depth a fold between two
/// faces is a gradual turn that the Laplacian of [`edge_mask`] no longer sees; this sees it.
pub fn crease_mask(
    normals: &[Vector],
    mask: &[bool],
    (width, height): (usize, usize),
    stride: usize,
    max_turn_deg: f32,
) -> Vec<bool> {
    let cos_max = max_turn_deg.to_radians().cos();
    let mut creases = vec![false; normals.len()];
    if normals.len() != width * height || mask.len() != normals.len() {
        return creases;
    }
    let turned = |a: usize, b: usize| {
        let (na, nb) = (normals[a], normals[b]);
        na != Vector::ZERO && nb != Vector::ZERO && na.dot(nb) < cos_max
    };
    for v in 0..height {
        for u in 0..width {
            let i = v * width + u;
            if !mask[i] {
                continue;
            }
            let across_row = u >= stride && u + stride < width && turned(i - stride, i + stride);
            let across_column =
                v >= stride && v + stride < height && turned(i - stride * width, i + stride * width);
            creases[i] = across_row || across_column;
        }
    }
    creases
}

/// # Panics
///
/// When `mask` does not hold `width * height` elements.
pub fn dilate(mask: &[bool], width: usize, height: usize, radius: usize) -> Vec<bool> {
    assert_eq!(mask.len(), width * height, "mask of {} pixels is not {width} x {height}", mask.len());
    if radius == 0 {
        return mask.to_vec();
    }
    // Separable: a window maximum along the rows, then along the columns, each by prefix counts.
    let mut rows = vec![false; mask.len()];
    let mut prefix = vec![0usize; width.max(height) + 1];
    for v in 0..height {
        let line = &mask[v * width..(v + 1) * width];
        for (u, &m) in line.iter().enumerate() {
            prefix[u + 1] = prefix[u] + m as usize;
        }
        for u in 0..width {
            let (lo, hi) = (u.saturating_sub(radius), (u + radius + 1).min(width));
            rows[v * width + u] = prefix[hi] > prefix[lo];
        }
    }
    let mut out = vec![false; mask.len()];
    for u in 0..width {
        for v in 0..height {
            prefix[v + 1] = prefix[v] + rows[v * width + u] as usize;
        }
        for v in 0..height {
            let (lo, hi) = (v.saturating_sub(radius), (v + radius + 1).min(height));
            out[v * width + u] = prefix[hi] > prefix[lo];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: &[&str]) -> (Vec<bool>, usize, usize) {
        let w = rows[0].len();
        (rows.iter().flat_map(|r| r.bytes().map(|b| b == b'#')).collect(), w, rows.len())
    }

    #[test]
    fn dilation_grows_by_a_square() {
        let (mask, w, h) =
            grid(&[".......", ".......", ".......", "...#...", ".......", ".......", "#......"]);
        let out = dilate(&mask, w, h, 1);
        let (expected, _, _) =
            grid(&[".......", ".......", "..###..", "..###..", "..###..", "##.....", "##....."]);
        assert_eq!(out, expected);
        assert_eq!(dilate(&mask, w, h, 0), mask);
        // Radius 2 (5 x 5) from the centre covers rows and columns 1..=5.
        let out = dilate(&mask, w, h, 2);
        for v in 0..h {
            for u in 0..w {
                let near_centre = (1..=5).contains(&u) && (1..=5).contains(&v);
                let near_corner = u <= 2 && v >= 4;
                assert_eq!(out[v * w + u], near_centre || near_corner, "({u}, {v})");
            }
        }
    }

    #[test]
    fn edges_are_the_mask_border_and_normal_creases() {
        // A 9 x 6 image: the left 5 columns face +z, the rest +x (a 90 deg crease), all masked
        // except the last row.
        let (w, h) = (9, 6);
        let normals: Vec<Vector> =
            (0..w * h).map(|i| if i % w < 5 { Vector::Z } else { Vector::X }).collect();
        let mask: Vec<bool> = (0..w * h).map(|i| i / w < 5).collect();
        let edges = edge_mask(&normals, &mask, w, h, 0.5);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let expected = if v == 5 {
                    false // unmasked: never an edge
                } else {
                    u == 0 || u == w - 1 || v == 0 || v == 4 || u == 4 || u == 5
                };
                assert_eq!(edges[i], expected, "({u}, {v})");
            }
        }
        // A gentle bend (about 5 deg per pixel, a cylinder's worth) stays below the threshold.
        let bent: Vec<Vector> = (0..w * h)
            .map(|i| {
                let a = 0.09 * (i % w) as f32;
                Vector::new(a.sin(), 0.0, a.cos())
            })
            .collect();
        let edges = edge_mask(&bent, &mask, w, h, 0.5);
        assert!(!edges[2 * w + 3] && !edges[2 * w + 4]);
    }

    #[test]
    fn pixels_without_normals_make_edges() {
        let (w, h) = (5, 5);
        let mut normals = vec![Vector::Z; w * h];
        normals[12] = Vector::ZERO;
        let mask = vec![true; w * h];
        let edges = edge_mask(&normals, &mask, w, h, 0.5);
        // The hole and its four neighbours, plus the image border.
        for i in [12, 7, 11, 13, 17] {
            assert!(edges[i], "{i}");
        }
        assert!(!edges[6] && !edges[8] && !edges[16] && !edges[18]);
    }

    #[test]
    fn segment_masks() {
        assert_eq!(mask_of_segment(&[0, 1, 2, 1], 1), vec![false, true, false, true]);
    }
}
