//! Pinhole camera: intrinsics, pixel rays, projection and the camera pose.

use math::{Matrix, Pose, Rotation, Vector};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics in pixels. Pixel `(u, v)` covers `[u, u+1) x [v, v+1)`; its centre is
/// `(u + 0.5, v + 0.5)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels (columns).
    pub width: u32,
    /// Image height in pixels (rows).
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
}

impl Intrinsics {
    /// Square pixels and a centred principal point, from the vertical field of view:
    /// `f = (height / 2) / tan(fovy / 2)`.
    pub fn from_fovy(width: u32, height: u32, fovy: f32) -> Self {
        let f = 0.5 * height as f32 / (0.5 * fovy).tan();
        Self { width, height, fx: f, fy: f, cx: 0.5 * width as f32, cy: 0.5 * height as f32 }
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Direction through the centre of pixel `(u, v)` in the camera frame, scaled so that its
    /// z component is 1: a point at z-depth `d` on this ray is `d * ray`.
    #[inline]
    pub fn pixel_ray(&self, u: u32, v: u32) -> Vector {
        Vector::new((u as f32 + 0.5 - self.cx) / self.fx, (v as f32 + 0.5 - self.cy) / self.fy, 1.0)
    }

    /// Continuous pixel coordinates of a camera-frame point; `None` behind the camera.
    #[inline]
    pub fn project(&self, p: Vector) -> Option<(f32, f32)> {
        (p.z > 1e-6).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }
}

/// A camera: intrinsics and the camera-to-world pose (the extrinsics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Pinhole parameters.
    pub intrinsics: Intrinsics,
    /// Camera frame to world frame.
    pub camera_to_world: Pose,
}

impl CameraModel {
    /// A camera at `eye` looking straight down (-z). The image's up direction is world +x and its
    /// right is world -y, so the image reads like the scene seen from the robot's side.
    pub fn looking_down(intrinsics: Intrinsics, eye: Vector) -> Self {
        // Columns are the camera axes in world coordinates: x_c = -y_w, y_c = -x_w, z_c = -z_w.
        let rotation = Rotation::from_mat3(&Matrix::from_cols(
            Vector::new(0.0, -1.0, 0.0),
            Vector::new(-1.0, 0.0, 0.0),
            Vector::new(0.0, 0.0, -1.0),
        ));
        Self { intrinsics, camera_to_world: Pose::from_parts(eye, rotation) }
    }

    /// A camera at `eye` looking at `target`, with `up` the world direction that appears up in
    /// the image.
    pub fn looking_at(intrinsics: Intrinsics, eye: Vector, target: Vector, up: Vector) -> Self {
        let z = (target - eye).normalize();
        let x = z.cross(up).normalize(); // camera x (right) = forward x up
        let y = z.cross(x); // camera y (down)
        let rotation = Rotation::from_mat3(&Matrix::from_cols(x, y, z));
        Self { intrinsics, camera_to_world: Pose::from_parts(eye, rotation) }
    }

    /// World-frame point on pixel `(u, v)`'s ray at z-depth `depth`.
    #[inline]
    pub fn unproject(&self, u: u32, v: u32, depth: f32) -> Vector {
        self.camera_to_world.transform_point(self.intrinsics.pixel_ray(u, v) * depth)
    }

    /// Continuous pixel coordinates and z-depth of a world point; `None` behind the camera.
    pub fn project_world(&self, p: Vector) -> Option<(f32, f32, f32)> {
        let pc = self.camera_to_world.inverse_transform_point(p);
        self.intrinsics.project(pc).map(|(u, v)| (u, v, pc.z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel::looking_down(
            Intrinsics::from_fovy(320, 240, 54f32.to_radians()),
            Vector::new(0.5, 0.0, 0.7),
        )
    }

    #[test]
    fn focal_length_matches_fovy() {
        let k = Intrinsics::from_fovy(320, 240, 54f32.to_radians());
        assert!((k.fy - 120.0 / 27f32.to_radians().tan()).abs() < 1e-3);
        assert_eq!((k.cx, k.cy), (160.0, 120.0));
    }

    #[test]
    fn looking_down_axes() {
        let c = camera();
        // Optical axis points down, image right is world -y, image down is world -x.
        let r = c.camera_to_world.rotation;
        assert!((r * Vector::Z - Vector::new(0.0, 0.0, -1.0)).length() < 1e-6);
        assert!((r * Vector::X - Vector::new(0.0, -1.0, 0.0)).length() < 1e-6);
        assert!((r * Vector::Y - Vector::new(-1.0, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn project_unproject_round_trip() {
        let c = camera();
        for (u, v) in [(0, 0), (319, 239), (160, 120), (17, 200)] {
            let p = c.unproject(u, v, 0.6);
            let (pu, pv, d) = c.project_world(p).unwrap();
            assert!((pu - (u as f32 + 0.5)).abs() < 1e-3 && (pv - (v as f32 + 0.5)).abs() < 1e-3);
            assert!((d - 0.6).abs() < 1e-5);
        }
    }

    #[test]
    fn looking_at_agrees_with_looking_down() {
        let k = Intrinsics::from_fovy(320, 240, 1.0);
        let a = CameraModel::looking_down(k, Vector::new(0.5, 0.0, 0.7));
        let b = CameraModel::looking_at(k, Vector::new(0.5, 0.0, 0.7), Vector::new(0.5, 0.0, 0.0), Vector::X);
        assert!(a.camera_to_world.rotation.dot(b.camera_to_world.rotation).abs() > 1.0 - 1e-6);
    }
}
