//! 6-DoF pose of a known object from one RGB-D frame and its segmentation mask.
//!
//! At run time perception knows the target's class and its mask, not its pose in the pile; the
//! feasibility models and the grasp conversion to the object frame need that pose. This crate
//! is the classical estimator that replaces the simulator's ground truth.
//!
//! Main types: [`Estimator`] (the configuration, builder style, and the pipeline), its result
//! [`PoseEstimate`], [`ModelTemplate`] (an object model prepared once) and [`PoseError`].
//!
//! # Method
//!
//! 1. **Observation**: the masked pixels back-projected to world points, normals from their
//!    neighbours, each pixel's colour classed as the model's label or body colour, and around
//!    the mask the nearest target pixel of every pixel (for silhouette pulls).
//! 2. **Hypotheses**: each of the six signed object axes turned onto the dominant observed
//!    normal (and onto world up), swept in 12 yaw steps about it, plus each axis along the
//!    observed points' long axis swept in 24 roll steps (an object lying on its side); those
//!    equal up to a symmetry of the shape dropped. Each is translated so that the centroid of
//!    what a coarse z-buffer of the model shows is the observed centroid, and ranked by a
//!    truncated misfit; the best 36 get a quick ICP fit (4 steps) and are ranked again.
//! 3. **Refinement**: the best 6 distinct fits, each first turned to the symmetric variant
//!    whose label agrees with the colours seen, get robust ICP: observed points to the nearest
//!    camera-facing model sample of the same colour class (point-to-plane), model samples
//!    projected into the image (depth on target pixels; a pull across the line of sight to
//!    the nearest target pixel where the model sticks out of the silhouette; nothing where
//!    something else is in front or beyond the image border), and every model sample below the
//!    table pushed up onto it. Model samples come from the parts' exact surfaces
//!    ([`ModelTemplate`]). Poses still 5 mm or more into the table are dropped.
//! 4. **Render and compare**: the refined poses near the best fit (at most 4), each with its
//!    variants under the shape's axis-aligned symmetries (a box turned half about any axis
//!    has the same depth image), are rendered by the world's camera renderer and compared
//!    with the observation: depth, occlusion-aware mask overlap and colour (chromaticity and
//!    brightness), which tells the label side of a box from its plain side. The lowest pixel
//!    cost wins and gets a last polish with every sample.
//!
//! # Limits
//!
//! - A symmetry that neither depth nor the visible colours break stays ambiguous: a box or
//!   the pitcher whose label face is out of sight can come out turned half about an axis, the
//!   square wood block a quarter turn; a box with its one label is the same turned half about
//!   the label normal, a can about its axis (see [`metrics`]).
//! - It needs the mask to cover most of the object: a heavily occluded object, or one cut by
//!   the image border, can be fitted to a wrong face. Occluders are recognised only by being
//!   in front of the model, and the only support modelled is the table.
//! - Thin features carry the orientation of round objects: the pitcher with its handle hidden
//!   underneath is held only by its label stripe (rotation errors up to ~15 deg).
//! - The object is assumed rigid and exactly the catalogue model; a real camera's noise and
//!   colours would need the tolerances retuned (depth 1 cm, chromaticity 0.15).
//! - The hypotheses, refinements and renderings run on every core (rayon), in an order that
//!   makes the result the single-threaded one; the model template (about 0.3 ms) is rebuilt
//!   every call unless the caller keeps it ([`Estimator::estimate_with`]).
//!
//! ```
//! use pose::Estimator;
//! use world::layout::pile_camera;
//! use world::{Catalogue, ObjectClass, SceneRenderer};
//! use math::{Pose, Rotation, Vector};
//!
//! let catalogue = Catalogue::builtin();
//! let model = catalogue.model(ObjectClass::SugarBox);
//! // A sugar box lying on its back on the table, yawed, seen by the pile camera.
//! let truth = Pose::from_parts(
//!     Vector::new(0.52, 0.03, world::layout::TABLE_TOP_Z + 0.019),
//!     Rotation::from_rotation_z(0.4) * Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2),
//! );
//! let mut scene = SceneRenderer::new();
//! scene.add_static(&world::layout::table_and_floor());
//! scene.add_object(model, truth, 1, None);
//! let camera = pile_camera();
//! let frame = scene.render(&camera);
//! let mask: Vec<bool> = frame.segmentation.iter().map(|&s| s == 1).collect();
//!
//! let estimate = Estimator::new().estimate(model, &frame.rgb, &frame.depth, &mask, &camera).unwrap();
//! assert!((estimate.pose.translation - truth.translation).length() < 0.01);
//! assert!(pose::metrics::rotation_error(model.class, truth.rotation, estimate.pose.rotation) < 0.1);
//! assert!(estimate.mask_iou > 0.9);
//! ```
#![warn(missing_docs)]

mod bound;
mod colour;
mod error;
mod estimator;
mod grid;
mod hypotheses;
mod icp;
pub mod metrics;
mod observation;
mod render_score;
mod template;

pub use bound::explained_bound;
pub use error::PoseError;
pub use estimator::Estimator;
pub use template::ModelTemplate;

/// An estimated pose and how well it explains the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseEstimate {
    /// Object frame to world frame.
    pub pose: math::Pose,
    /// Root mean square difference between the observed and the rendered depth where both see
    /// the target, m.
    pub depth_rmse: f32,
    /// Intersection over union of the rendered model and the mask, not counting rendered pixels
    /// where something observed lies in front of the model (occlusion).
    pub mask_iou: f32,
    /// Share of the observed points used for the fit that lie within 5 mm of the model surface.
    pub inlier_fraction: f32,
    /// Share of the pixels both the rendered model and the mask cover whose observed colour is
    /// the rendered one (chromaticity and brightness): how much the masked object looks like
    /// the model where the two overlap.
    pub colour_agreement: f32,
    /// Share of the rendered model's pixels where the camera sees more than 1 cm beyond its
    /// surface: free space where the model would be. A model fitted to a smaller object's
    /// pixels sticks out over what lies behind it.
    pub see_through: f32,
}

/// How well a model at a given pose explains a mask ([`Estimator::explanations`]): the
/// measures of a [`PoseEstimate`] that need no fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Explanation {
    /// As [`PoseEstimate::mask_iou`].
    pub mask_iou: f32,
    /// As [`PoseEstimate::colour_agreement`].
    pub colour_agreement: f32,
}

impl From<&PoseEstimate> for Explanation {
    fn from(e: &PoseEstimate) -> Self {
        Explanation { mask_iou: e.mask_iou, colour_agreement: e.colour_agreement }
    }
}
