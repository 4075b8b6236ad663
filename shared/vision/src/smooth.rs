//! Depth smoothing that keeps edges: what a real camera's depth needs before normals are taken
//! from neighbouring pixels (with a millimetre of noise on 2 mm pixels, a one-pixel normal turns
//! by tens of degrees).

/// `depth` (z-depth, m, 0 or non-finite where there is no return) with each return replaced by
/// the mean of the returns in the `(2 radius + 1)^2` window around it that lie within
/// `max_step_m` of it: a plane's noise averages out, a step between two surfaces stays a step.
/// Pixels without a return keep none.
pub fn smooth_depth(depth: &[f32], width: usize, height: usize, radius: usize, max_step_m: f32) -> Vec<f32> {
    let valid = |d: f32| d.is_finite() && d > 0.0;
    let mut out = depth.to_vec();
    if depth.len() != width * height {
        return out;
    }
    for v in 0..height {
        for u in 0..width {
            let z = depth[v * width + u];
            if !valid(z) {
                continue;
            }
            let (mut sum, mut n) = (0.0f32, 0u32);
            for y in v.saturating_sub(radius)..(v + radius + 1).min(height) {
                for x in u.saturating_sub(radius)..(u + radius + 1).min(width) {
                    let d = depth[y * width + x];
                    if valid(d) && (d - z).abs() <= max_step_m {
                        sum += d;
                        n += 1;
                    }
                }
            }
            out[v * width + u] = sum / n as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_noisy_plane_flattens_and_a_step_stays_a_step() {
        let (w, h) = (20, 10);
        // Left half 0.60 m with +-1 mm noise, right half 0.55 m; one pixel without a return.
        let mut depth: Vec<f32> = (0..w * h)
            .map(|i| if i % w < 10 { 0.60 + if i % 2 == 0 { 0.001 } else { -0.001 } } else { 0.55 })
            .collect();
        depth[55] = 0.0;
        let s = smooth_depth(&depth, w, h, 2, 0.01);
        assert!((s[5 * w + 4] - 0.60).abs() < 3e-4, "{}", s[5 * w + 4]);
        assert!((s[5 * w + 12] - 0.55).abs() < 1e-6, "{}", s[5 * w + 12]);
        assert!((s[5 * w + 9] - 0.60).abs() < 1e-3, "the step blurred: {}", s[5 * w + 9]);
        assert_eq!(s[55], 0.0);
    }
}
