//! How well any pose of a model could explain a mask, bounded without fitting it: which of
//! the other catalogue models are worth a full estimate when perception asks whether a mask
//! is really the object named.
//!
//! The render-and-compare score's `IoU x colour agreement` is `(overlap - differ) / union`,
//! where every mask pixel is in the union and only rendered mask pixels overlap. Two bounds
//! follow, each over the mask's pixels:
//! - **silhouette**: a model covers at most its bounding box's largest projection, so
//!   `overlap <= that area in pixels`;
//! - **colour**: an observed colour that no shade of any of the model's colours comes within
//!   the renderer's chromaticity tolerance of differs from the rendering wherever the model is
//!   drawn, so only the other pixels can count.

use vision::CameraModel;
use world::ObjectModel;
use world::render::{AMBIENT, DIFFUSE};

use crate::colour::{MATCH, chroma, distance};

/// The nearest depth the silhouette bound scales at (a model in front of the camera).
const MIN_SILHOUETTE_DEPTH: f32 = 0.05;
/// Shades tried between [`AMBIENT`] and `AMBIENT + DIFFUSE`: finer than any step of a
/// channel's rounding (1/255 of a shade at full brightness).
const SHADES: usize = 1024;

/// The most `IoU x colour agreement` any pose of `model` can reach on `mask` (the lesser of
/// the silhouette and colour bounds); 0 for an empty mask.
pub fn explained_bound(
    model: &ObjectModel,
    camera: &CameraModel,
    rgb: &[u8],
    depth: &[f32],
    mask: &[bool],
) -> f32 {
    let pixels = mask.iter().filter(|&&m| m).count();
    if pixels == 0 {
        return 0.0;
    }
    let nearest = mask
        .iter()
        .zip(depth)
        .filter(|&(&m, &d)| m && d.is_finite() && d > 0.0)
        .map(|(_, &d)| d)
        .fold(f32::INFINITY, f32::min);
    let silhouette = largest_silhouette(model, camera, nearest) / pixels as f32;
    silhouette.min(colour_bound(model, rgb, mask, pixels)).min(1.0)
}

/// The most pixels `model` can cover in `camera`'s image, fitted to a surface whose nearest
/// point is `nearest` m deep: its bounding box's largest projection (for edges a, b, c,
/// sqrt((ab)^2 + (bc)^2 + (ca)^2), the box's area seen along the best direction) at the depth
/// of the model's nearest point, which lies at most its diagonal in front of the surface it is
/// fitted to.
fn largest_silhouette(model: &ObjectModel, camera: &CameraModel, nearest: f32) -> f32 {
    let e = 2.0 * model.local_aabb.half_extents();
    let area = ((e.x * e.y).powi(2) + (e.y * e.z).powi(2) + (e.z * e.x).powi(2)).sqrt();
    let depth = (nearest - e.length()).max(MIN_SILHOUETTE_DEPTH);
    area * camera.intrinsics.fx * camera.intrinsics.fy / (depth * depth)
}

/// The share of the mask's `pixels` whose observed colour some rendering of `model` does not
/// differ from: dark ones (a dark colour never differs), and those within the chromaticity
/// tolerance of some shade of one of its colours. 1 when a colour of the model can be drawn
/// dark.
fn colour_bound(model: &ObjectModel, rgb: &[u8], mask: &[bool], pixels: usize) -> f32 {
    // Each colour's chromaticity and how far its shades' rounding can move it.
    let mut colours = Vec::new();
    for c in model.parts.iter().map(|p| p.colour).chain([model.label_colour]) {
        let mut drift = 0.0f32;
        let Some(base) = chroma(&c) else { return 1.0 };
        for k in 0..=SHADES {
            let shade = AMBIENT + DIFFUSE * k as f32 / SHADES as f32;
            let drawn = c.map(|x| (x as f32 * shade).round().min(255.0) as u8);
            match chroma(&drawn) {
                Some(d) => drift = drift.max(distance(base, d)),
                None => return 1.0,
            }
        }
        colours.push((base, MATCH + drift));
    }
    let can_agree = mask
        .iter()
        .enumerate()
        .filter(|&(_, &m)| m)
        .filter(|&(i, _)| {
            let o = &rgb[3 * i..3 * i + 3];
            match chroma(o) {
                None => true,
                Some(o) => colours.iter().any(|&(c, reach)| distance(o, c) <= reach),
            }
        })
        .count();
    can_agree as f32 / pixels as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use math::{Pose, Rotation, Vector};
    use world::layout::pile_camera;
    use world::{Catalogue, ObjectClass, SceneRenderer};

    /// A model resting on the table under the pile camera, and what the camera sees of it.
    fn seen(class: ObjectClass) -> (Vec<u8>, Vec<f32>, Vec<bool>) {
        let cat = Catalogue::builtin();
        let model = cat.model(class);
        let half = model.local_aabb.half_extents();
        let pose = Pose::from_parts(
            Vector::new(0.5, 0.0, world::layout::TABLE_TOP_Z + half.z - model.local_aabb.center().z),
            Rotation::IDENTITY,
        );
        let mut r = SceneRenderer::new();
        r.add_object(model, pose, 7, None);
        let f = r.render(&pile_camera());
        let mask = f.segmentation.iter().map(|&s| s == 7).collect();
        (f.rgb, f.depth, mask)
    }

    #[test]
    fn no_fit_of_any_model_exceeds_its_bound() {
        let cat = Catalogue::builtin();
        let camera = pile_camera();
        for class in ObjectClass::ALL {
            let (rgb, depth, mask) = seen(class);
            let own = explained_bound(cat.model(class), &camera, &rgb, &depth, &mask);
            assert!(own >= 0.999, "{class:?} bounds its own rendering at {own}");
            // Every model fitted to the mask, the one rendered included, stays within its bound.
            for model in ObjectClass::ALL {
                let bound = explained_bound(cat.model(model), &camera, &rgb, &depth, &mask);
                let fit = crate::Estimator::new().estimate(cat.model(model), &rgb, &depth, &mask, &camera);
                assert!(fit.is_ok() || model != class, "{class:?} fits itself: {fit:?}");
                if let Ok(e) = fit {
                    let explained = e.mask_iou * e.colour_agreement;
                    assert!(
                        explained <= bound + 1e-6,
                        "{model:?} on {class:?}: fit {explained} above bound {bound}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_small_model_or_foreign_colours_cannot_explain_a_big_mask() {
        let cat = Catalogue::builtin();
        let camera = pile_camera();
        let (rgb, depth, mask) = seen(ObjectClass::CrackerBox);
        let tuna = explained_bound(cat.model(ObjectClass::TunaFishCan), &camera, &rgb, &depth, &mask);
        assert!(tuna < 0.5, "a tuna can could explain {tuna} of a cracker box");
        assert_eq!(
            explained_bound(
                cat.model(ObjectClass::TunaFishCan),
                &camera,
                &rgb,
                &depth,
                &vec![false; mask.len()]
            ),
            0.0
        );
    }
}
