//! A prior orientation chooses among the symmetric poses a frame cannot tell apart, and only
//! among those: a box with its label on top is estimated as the half turn (about the label's
//! normal) nearest the prior; one whose label is seen on a side keeps the label facing where
//! it is seen, whatever the prior says; a right prior never turns a right estimate. In both
//! worlds: the realistic camera's noise and calibration error must not pass for a label.

use math::{Rotation, Vector, rotation_angle_between};
use pose::metrics::rotation_error;
use pose::{Estimator, ModelTemplate};
use scene::{Conditions, Scene};
use world::catalogue::FRONT;
use world::render::segment_of_pile_object;
use world::{Catalogue, ObjectClass, Realism, RgbdFrame};

/// A box in a generated pile: its scene, its index, its label pixels seen, and where its
/// label faces (world z of the label's normal).
struct Case {
    seed: u64,
    index: usize,
    label_px: usize,
    label_up: f32,
}

/// Scene `seed` as episode 0 of its task 0 finds it in `realism` (the pile at rest in its
/// physics) and the camera's first frame of it, with the segmentation (the test is the world).
fn look(cat: &Catalogue, seed: u64, realism: Realism) -> (Scene, RgbdFrame) {
    let scene = Scene::generate(cat, seed).expect("scene");
    let conditions = Conditions::draw(realism, cat, &scene, 0, 0).expect("conditions");
    (conditions.at_rest(&scene), conditions.camera_frame(cat, &scene))
}

/// Whether pixel colour `c` has the chromaticity of `colour` (within 0.05).
fn shows(c: &[u8], colour: [u8; 3]) -> bool {
    let sum = |c: &[u8]| c.iter().map(|&x| x as f32).sum::<f32>();
    let (s, t) = (sum(c), sum(&colour));
    s >= 0.34 * t
        && (0..3).map(|k| (c[k] as f32 / s.max(1.0) - colour[k] as f32 / t).abs()).sum::<f32>() < 0.05
}

/// Boxes well in view in scenes `seeds`.
fn boxes(cat: &Catalogue, seeds: std::ops::Range<u64>, realism: Realism) -> Vec<Case> {
    let mut out = Vec::new();
    for seed in seeds {
        let (scene, frame) = look(cat, seed, realism);
        for (index, o) in scene.objects.iter().enumerate() {
            let is_box = matches!(o.class, ObjectClass::SugarBox | ObjectClass::CrackerBox);
            if !is_box || scene.visible[index] < 0.95 {
                continue;
            }
            let segment = segment_of_pile_object(index);
            let label = cat.model(o.class).label_colour;
            let label_px = frame
                .rgb
                .chunks(3)
                .zip(&frame.segmentation)
                .filter(|&(c, &s)| s == segment && shows(c, label))
                .count();
            out.push(Case { seed, index, label_px, label_up: (o.pose.rotation * FRONT).z });
        }
    }
    out
}

#[test]
fn the_prior_chooses_among_the_half_turns_the_colours_cannot_tell_apart() {
    the_prior_chooses_in(Realism::Ideal);
}

#[test]
fn the_prior_chooses_among_the_half_turns_a_noisy_frame_cannot_tell_apart() {
    the_prior_chooses_in(Realism::Realistic);
}

fn the_prior_chooses_in(realism: Realism) {
    let cat = Catalogue::builtin();
    let estimator = Estimator::new();
    // A prior 20 deg off, as a foreseen rest may be.
    let tilt = Rotation::from_axis_angle(Vector::new(1.0, 1.0, 0.0).normalize(), 20f32.to_radians());
    let error_deg = |r: Rotation, target: Rotation| rotation_angle_between(r, target).to_degrees();
    let (mut cases, mut right_prior_kept, mut up_followed, mut up, mut side_kept, mut side) =
        (0, 0, 0, 0, 0, 0);
    for case in boxes(&cat, 0..40, realism) {
        let (scene, frame) = look(&cat, case.seed, realism);
        let object = scene.objects[case.index];
        let model = cat.model(object.class);
        let segment = segment_of_pile_object(case.index);
        let mask: Vec<bool> = frame.segmentation.iter().map(|&s| s == segment).collect();
        let truth = object.pose.rotation;
        // The half turn about the object's axis that stands vertical: from above it looks the
        // same but for where the label went.
        let up_in_object = truth.inverse() * Vector::Z;
        let template = ModelTemplate::new(model, 2000, 0);
        let flip = *template
            .symmetries()
            .iter()
            .skip(1)
            .max_by(|a, b| {
                (**a * up_in_object).dot(up_in_object).total_cmp(&(**b * up_in_object).dot(up_in_object))
            })
            .expect("a box has half turns");
        let estimate = |prior: Rotation| {
            estimator
                .estimate_near(model, &frame.rgb, &frame.depth, &mask, &frame.camera, prior)
                .expect("estimate")
                .pose
                .rotation
        };
        // Up to the half turn that keeps the label where it is: no camera tells those apart.
        let near_truth = rotation_error(object.class, truth, estimate(truth * tilt)).to_degrees();
        let flipped = estimate(truth * flip * tilt);
        let near_flip = error_deg(flipped, truth);
        // Where the label faces: a half turn about its own normal shows the same.
        let facing_deg = ((flipped * FRONT).dot(truth * FRONT)).clamp(-1.0, 1.0).acos().to_degrees();
        eprintln!(
            "seed {} object {} {:?}, label {} px, facing z {:.2}: prior near the truth -> {near_truth:.1} deg, near the half turn -> {near_flip:.1} deg from the truth, the label facing {facing_deg:.1} deg off",
            case.seed, case.index, object.class, case.label_px, case.label_up
        );
        cases += 1;
        right_prior_kept += usize::from(near_truth < 15.0);
        if case.label_up > 0.9 {
            // The label on top turns in place: only the prior can tell.
            up += 1;
            up_followed += usize::from(error_deg(flipped, truth * flip) < 15.0);
        } else if case.label_up.abs() < 0.5 && case.label_px > 200 {
            // The label on a side seen: it says where the label faces, not the prior.
            side += 1;
            side_kept += usize::from(facing_deg < 15.0);
        }
    }
    eprintln!(
        "{realism:?}: {cases} boxes, {right_prior_kept} right priors kept, {up_followed} of {up} label-on-top boxes follow the prior, {side_kept} of {side} label-on-a-side boxes keep the label's turn"
    );
    assert!(up >= 3 && side >= 3, "{up} boxes with the label on top, {side} with it on a side in view");
    assert!(right_prior_kept * 10 >= cases * 9, "{right_prior_kept} of {cases} right priors kept");
    assert!(up_followed * 10 >= up * 9, "{up_followed} of {up} label-on-top boxes follow the prior");
    assert!(side_kept * 10 >= side * 9, "{side_kept} of {side} label-on-a-side boxes keep the label's turn");
}
