//! Depth image to organised point cloud and per-pixel normals.

use math::Vector;
use vision::CameraModel;

use crate::GraspError;

/// The NaN point that marks a pixel without a return.
const INVALID: Vector = Vector::splat(f32::NAN);

/// Organised point cloud (world frame, row-major like the image) from a z-depth image; invalid
/// pixels (depth <= 0 or non-finite) are NaN.
pub fn point_cloud(depth: &[f32], camera: &CameraModel) -> Result<Vec<Vector>, GraspError> {
    check_len("depth image", depth.len(), camera)?;
    let width = camera.intrinsics.width as usize;
    Ok(depth
        .iter()
        .enumerate()
        .map(|(i, &d)| {
            if d.is_finite() && d > 0.0 {
                camera.unproject((i % width) as u32, (i / width) as u32, d)
            } else {
                INVALID
            }
        })
        .collect())
}

/// Per-pixel unit normals from the cross product of neighbour differences (central differences
/// where both neighbours are valid, one-sided otherwise), oriented toward the camera; zero where
/// undefined (the pixel is invalid, has no valid neighbour along a row or a column, or the two
/// differences are parallel).
///
/// # Panics
///
/// When `cloud` does not hold `width * height` points.
pub fn normals(cloud: &[Vector], width: usize, height: usize, camera_origin: Vector) -> Vec<Vector> {
    assert_eq!(
        cloud.len(),
        width * height,
        "point cloud of {} points is not {width} x {height}",
        cloud.len()
    );
    let valid = |j: usize| cloud[j].is_finite();
    let mut out = vec![Vector::ZERO; cloud.len()];
    for v in 0..height {
        for u in 0..width {
            let i = v * width + u;
            if !valid(i) {
                continue;
            }
            let left = (u > 0).then(|| i - 1).filter(|&j| valid(j));
            let right = (u + 1 < width).then_some(i + 1).filter(|&j| valid(j));
            let up = (v > 0).then(|| i - width).filter(|&j| valid(j));
            let down = (v + 1 < height).then_some(i + width).filter(|&j| valid(j));
            let (Some(du), Some(dv)) = (difference(cloud, i, left, right), difference(cloud, i, up, down))
            else {
                continue;
            };
            let n = du.cross(dv);
            let len = n.length();
            // Parallel (or degenerate) differences give no plane.
            if len.is_nan() || len <= 1e-4 * du.length() * dv.length() {
                continue;
            }
            let n = n / len;
            out[i] = if n.dot(camera_origin - cloud[i]) < 0.0 { -n } else { n };
        }
    }
    out
}

/// Difference across pixel `i` between its valid neighbours `before` and `after`: central when
/// both are valid, one-sided when one is.
fn difference(cloud: &[Vector], i: usize, before: Option<usize>, after: Option<usize>) -> Option<Vector> {
    match (before, after) {
        (Some(a), Some(b)) => Some(cloud[b] - cloud[a]),
        (None, Some(b)) => Some(cloud[b] - cloud[i]),
        (Some(a), None) => Some(cloud[i] - cloud[a]),
        (None, None) => None,
    }
}

/// Checks that an image-sized buffer of `camera` holds `got` elements.
pub(crate) fn check_len(buffer: &'static str, got: usize, camera: &CameraModel) -> Result<(), GraspError> {
    let k = &camera.intrinsics;
    let expected = k.pixel_count();
    if got == expected {
        Ok(())
    } else {
        Err(GraspError::BufferSize { buffer, got, expected, width: k.width, height: k.height })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vision::Intrinsics;

    fn camera(w: u32, h: u32) -> CameraModel {
        CameraModel::looking_down(Intrinsics::from_fovy(w, h, 54f32.to_radians()), Vector::new(0.5, 0.0, 0.7))
    }

    #[test]
    fn cloud_unprojects_valid_pixels_and_marks_the_rest_nan() {
        let cam = camera(4, 3);
        let mut depth = vec![0.5f32; 12];
        depth[1] = 0.0;
        depth[2] = f32::NAN;
        depth[3] = -1.0;
        depth[4] = f32::INFINITY;
        let cloud = point_cloud(&depth, &cam).unwrap();
        for (i, p) in cloud.iter().enumerate().take(5).skip(1) {
            assert!(p.is_nan(), "pixel {i}");
        }
        assert_eq!(cloud[5], cam.unproject(1, 1, 0.5));
        assert!((cloud[0].z - 0.2).abs() < 1e-6);
    }

    #[test]
    fn cloud_rejects_a_wrong_size() {
        let err = point_cloud(&[0.5; 11], &camera(4, 3)).unwrap_err();
        assert_eq!(
            err,
            GraspError::BufferSize { buffer: "depth image", got: 11, expected: 12, width: 4, height: 3 }
        );
    }

    #[test]
    fn normals_of_a_tilted_plane_face_the_camera() {
        // A plane through (0.5, 0, 0.2) with normal n, seen by the downward camera: depth per
        // pixel from the ray-plane intersection.
        let cam = camera(16, 12);
        let n = Vector::new(0.3, -0.2, 1.0).normalize();
        let p0 = Vector::new(0.5, 0.0, 0.2);
        let eye = cam.camera_to_world.translation;
        let mut depth = vec![0.0f32; 16 * 12];
        for v in 0..12 {
            for u in 0..16 {
                let dir = cam.camera_to_world.rotation * cam.intrinsics.pixel_ray(u, v);
                // eye + t dir on the plane; dir has unit camera z, so t is the z-depth.
                depth[(v * 16 + u) as usize] = n.dot(p0 - eye) / n.dot(dir);
            }
        }
        // A hole: its neighbours fall back to one-sided differences.
        depth[5 * 16 + 7] = 0.0;
        let cloud = point_cloud(&depth, &cam).unwrap();
        let normals = normals(&cloud, 16, 12, eye);
        for (i, m) in normals.iter().enumerate() {
            if i == 5 * 16 + 7 {
                assert_eq!(*m, Vector::ZERO);
            } else {
                assert!(m.dot(n) > 0.9999, "pixel {i}: {m}");
            }
        }
        // Seen from below, the same plane's normals flip toward that viewer.
        let below = normals_from(&cloud, Vector::new(0.5, 0.0, -1.0));
        assert!(below[0].dot(n) < -0.9999);
    }

    fn normals_from(cloud: &[Vector], origin: Vector) -> Vec<Vector> {
        normals(cloud, 16, 12, origin)
    }

    #[test]
    fn isolated_pixels_and_lines_have_no_normal() {
        let cam = camera(5, 4);
        let mut depth = vec![0.0f32; 20];
        depth[6] = 0.5; // isolated
        for u in 0..5 {
            depth[15 + u] = 0.5; // a single row: no vertical difference
        }
        let cloud = point_cloud(&depth, &cam).unwrap();
        let n = normals(&cloud, 5, 4, cam.camera_to_world.translation);
        assert!(n.iter().all(|m| *m == Vector::ZERO));
    }
}
