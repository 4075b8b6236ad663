//! Accuracy on generated piles: each task target's pose estimated from the rendered frame and
//! its true mask, compared with the simulator's ground truth (errors modulo the objects'
//! symmetries, see `pose::metrics`).
//!
//! Measured on the 2-core development machine (release and debug agree; the estimator is
//! deterministic): task targets of scenes 0-29, 43 objects: 43 within 1 cm and 15 deg, position
//! error p50 0.1 mm / p90 0.4 mm / max 2.8 mm, rotation p50 0.0 / p90 0.2 / max 10.5 deg (the
//! pitcher of scene 18, its handle hidden under it), ADD p50 0.1 mm / p90 0.4 mm.

use math::Pose;
use pose::metrics::{mean_surface_distance, position_error, rotation_error};
use pose::{Estimator, ModelTemplate};
use scene::Scene;
use world::layout::pile_camera;
use world::render::segment_of_pile_object;
use world::{Catalogue, ObjectClass};

/// How one estimate went; an estimator error counts as infinitely wrong.
struct Outcome {
    seed: u64,
    class: ObjectClass,
    position_mm: f32,
    rotation_deg: f32,
    add_mm: f32,
    iou: f32,
    /// Whether any masked pixel shows the label colour (else a label flip cannot be seen).
    label_seen: bool,
}

impl Outcome {
    fn good(&self) -> bool {
        self.position_mm <= 10.0 && self.rotation_deg <= 15.0
    }
}

/// Estimates the pose of every distinct task target of scenes `seeds` (with `all_visible`, of
/// every pile object at least 95% visible instead).
fn evaluate(seeds: std::ops::Range<u64>, all_visible: bool) -> Vec<Outcome> {
    let cat = Catalogue::builtin();
    let camera = pile_camera();
    let estimator = Estimator::new();
    let mut out = Vec::new();
    for seed in seeds {
        let scene = Scene::generate(&cat, seed).expect("scene");
        let frame = scene.camera_frame(&cat);
        let mut targets: Vec<usize> = if all_visible {
            (0..scene.objects.len()).filter(|&i| scene.visible[i] >= scene::task::MIN_VISIBLE).collect()
        } else {
            scene.tasks.iter().map(|t| t.target_index).collect()
        };
        targets.sort_unstable();
        targets.dedup();
        for i in targets {
            let object = scene.objects[i];
            let model = cat.model(object.class);
            let segment = segment_of_pile_object(i);
            let mask: Vec<bool> = frame.segmentation.iter().map(|&s| s == segment).collect();
            let label_seen = frame.rgb.chunks(3).zip(&mask).any(|(c, &m)| m && shows(c, model.label_colour));
            let mut outcome = Outcome {
                seed,
                class: object.class,
                position_mm: f32::INFINITY,
                rotation_deg: f32::INFINITY,
                add_mm: f32::INFINITY,
                iou: 0.0,
                label_seen,
            };
            match estimator.estimate(model, &frame.rgb, &frame.depth, &mask, &camera) {
                Ok(estimate) => {
                    // Samples for the surface distance from another seed than the estimator's.
                    let template = ModelTemplate::new(model, 1000, 99);
                    let truth: Pose = object.pose;
                    outcome.position_mm = 1000.0 * position_error(&truth, &estimate.pose);
                    outcome.rotation_deg =
                        rotation_error(object.class, truth.rotation, estimate.pose.rotation).to_degrees();
                    outcome.add_mm = 1000.0 * mean_surface_distance(&template, &truth, &estimate.pose);
                    outcome.iou = estimate.mask_iou;
                }
                Err(e) => eprintln!("seed {seed} {}: {e}", object.class),
            }
            out.push(outcome);
        }
    }
    out
}

/// Whether pixel colour `c` is a shade of `colour` (same chromaticity within 0.05, brightness
/// within the renderer's shading range).
fn shows(c: &[u8], colour: [u8; 3]) -> bool {
    let sum = |c: &[u8]| c.iter().map(|&x| x as f32).sum::<f32>();
    let (s, t) = (sum(c), sum(&colour));
    let close = (0..3).map(|k| (c[k] as f32 / s.max(1.0) - colour[k] as f32 / t).abs()).sum::<f32>() < 0.05;
    close && s >= 0.34 * t && s <= 1.01 * t
}

fn percentile(values: impl Iterator<Item = f32>, q: f32) -> f32 {
    let mut v: Vec<f32> = values.collect();
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f32 * q).round() as usize]
}

/// One error measure of an outcome.
type Column = fn(&Outcome) -> f32;

/// Prints every outcome (or only the misses) and the error distribution.
fn report(outcomes: &[Outcome], misses_only: bool) {
    for o in outcomes.iter().filter(|o| !misses_only || !o.good()) {
        eprintln!(
            "seed {:3} {:22} pos {:7.1} mm rot {:6.1} deg ADD {:7.1} mm IoU {:.3} label seen {}",
            o.seed,
            o.class.ycb_id(),
            o.position_mm,
            o.rotation_deg,
            o.add_mm,
            o.iou,
            o.label_seen
        );
    }
    let columns: [(&str, Column); 3] =
        [("position mm", |o| o.position_mm), ("rotation deg", |o| o.rotation_deg), ("ADD mm", |o| o.add_mm)];
    for (name, f) in columns {
        let q = |q| percentile(outcomes.iter().map(f), q);
        eprintln!("{name}: p50 {:.1} p80 {:.1} p90 {:.1} max {:.1}", q(0.5), q(0.8), q(0.9), q(1.0));
    }
    let good = outcomes.iter().filter(|o| o.good()).count();
    eprintln!("{good} of {} within 1 cm and 15 deg", outcomes.len());
}

#[test]
fn task_targets_are_located_within_a_centimetre_and_15_degrees() {
    let outcomes = evaluate(0..30, false);
    report(&outcomes, false);
    let n = outcomes.len();
    assert!(n >= 40, "{n} targets");
    // Measured: all 43. The bound leaves room for the odd hidden-handle pitcher.
    let good = outcomes.iter().filter(|o| o.good()).count();
    assert!(good * 10 >= n * 9, "{good} of {n} within 1 cm and 15 deg");
    let median_add = percentile(outcomes.iter().map(|o| o.add_mm), 0.5);
    let p90_add = percentile(outcomes.iter().map(|o| o.add_mm), 0.9);
    assert!(median_add <= 2.0 && p90_add <= 10.0, "ADD p50 {median_add:.1} mm, p90 {p90_add:.1} mm");
    let p90_position = percentile(outcomes.iter().map(|o| o.position_mm), 0.9);
    assert!(p90_position <= 5.0, "position p90 {p90_position:.1} mm");
}

#[test]
#[ignore = "slow: 100 scenes, every well-visible object; run with --ignored for the numbers"]
fn every_visible_object_of_100_scenes() {
    let outcomes = evaluate(100..200, true);
    report(&outcomes, true);
    let n = outcomes.len();
    let good = outcomes.iter().filter(|o| o.good()).count();
    // Measured: 443 of 464; 17 of the misses show no label pixel at all (a box, the wood block
    // or the pitcher whose label face is out of sight: a symmetric turn nothing can see).
    assert!(good * 10 >= n * 9, "{good} of {n} within 1 cm and 15 deg");
}
