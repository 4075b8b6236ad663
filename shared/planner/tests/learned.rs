//! The learned planners on the committed models, on held-out scenes (seeds far above the
//! training data's).

use std::path::PathBuf;

use episode::{PlanContext, Planner};
use grasp::mask_of_segment;
use planner::{Kind, LearnedPlanner, MASK_THRESHOLDS, Perceived, Perceiver, estimate_target, mask_above};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scene::task::{eligible_targets, phrase};
use scene::{Reference, Scene};
use world::render::segment_of_pile_object;
use world::{Catalogue, Face, Level, Shelf};

/// Held-out scene seeds: the committed models were trained on seeds below 2560.
const HELD_OUT: u64 = 50_000;

fn models_dir() -> PathBuf {
    models::env_models_dir()
}

fn perceiver() -> Perceiver {
    let m = models::Manifest::load(&models_dir()).expect("manifest");
    Perceiver::new(
        models::TextEncoder::open(&m, 1).expect("text"),
        models::SceneTask::open(&m, 1).expect("scene-task"),
    )
    .expect("grounding lexicon embeds")
}

#[test]
fn prompts_without_a_target_say_why() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, HELD_OUT).expect("scene");
    let frame = scene.camera_frame(&catalogue);
    let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
    let mut p = perceiver();
    for (prompt, why) in [
        ("", "empty"),
        ("place the banana on the top shelf", "names no known object"),
        ("put it somewhere nice", "names no known object"),
    ] {
        let r =
            p.perceive(&frame.rgb, &frame.depth, &frame.camera, prompt, &shelf, &catalogue).expect("runs");
        assert!(r.target.is_none(), "{prompt:?} chose {:?}", r.target);
        assert!(r.reason.as_deref().is_some_and(|s| s.contains(why)), "{prompt:?}: {:?}", r.reason);
    }
    // a frame with nothing on the table: no target object is visible
    let empty = Scene { objects: vec![], visible: vec![], ..scene.clone() };
    let frame = empty.camera_frame(&catalogue);
    let r = p
        .perceive(&frame.rgb, &frame.depth, &frame.camera, &scene.tasks[0].prompt, &shelf, &catalogue)
        .expect("runs");
    assert!(r.target.is_none(), "empty table chose {:?} ({} px)", r.target, r.mask_pixels);
}

#[test]
fn a_sentence_naming_another_object_selects_that_object() {
    let catalogue = Catalogue::builtin();
    let mut p = perceiver();
    let (mut tried, mut right) = (0, 0);
    for seed in HELD_OUT..HELD_OUT + 40 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let eligible = eligible_targets(&scene.objects, &scene.visible);
        let classes: Vec<_> = eligible.iter().map(|&i| scene.objects[i].class).collect();
        // two different named targets, each unique in the pile
        let unique: Vec<_> = classes
            .iter()
            .copied()
            .filter(|c| scene.objects.iter().filter(|o| o.class == *c).count() == 1)
            .collect();
        if unique.len() < 2 || unique[0] == unique[1] {
            continue;
        }
        let frame = scene.camera_frame(&catalogue);
        let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
        for &c in &unique[..2] {
            let prompt =
                phrase(world::instruction::Wording::CANONICAL, Reference::Name, c, Level::Middle, Face::Left);
            let r = p
                .perceive(&frame.rgb, &frame.depth, &frame.camera, &prompt, &shelf, &catalogue)
                .expect("runs");
            tried += 1;
            right += usize::from(r.predicted == c);
        }
        if tried >= 20 {
            break;
        }
    }
    assert!(tried >= 10, "only {tried} prompts");
    // scene-task validation accuracy is ~97%; demand a clear majority, not luck
    assert!(right * 10 >= tried * 8, "{right} of {tried} prompts selected the named object");
}

/// Mean M1 * M2 of the 40 samples for one task, with or without guidance, same noise.
fn sample_scores(
    planner: &mut LearnedPlanner,
    catalogue: &Catalogue,
    scene: &Scene,
    task: usize,
) -> Option<f64> {
    let frame = scene.camera_frame(catalogue);
    let belief = simworld::oracle_belief(
        catalogue,
        scene,
        &scene.tasks[task],
        &frame,
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .ok()?;
    let t = &scene.tasks[task];
    let ctx = PlanContext {
        catalogue,
        belief: &belief,
        prompt: &t.prompt,
        frame: &frame,
        oracle_target: Some(t.target_class),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    planner.propose(&ctx, &mut rng);
    let s = planner.last.as_ref()?.samples.as_ref()?;
    Some(s.m1.iter().zip(&s.m2).map(|(a, b)| f64::from(a * b)).sum::<f64>() / s.m1.len() as f64)
}

#[test]
fn guidance_raises_the_feasibility_of_the_samples() {
    let catalogue = Catalogue::builtin();
    let dir = models_dir();
    let mut guided = LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &dir, 1).expect("opens");
    let mut plain = LearnedPlanner::open(Kind::ReorientDiff { guided: false }, &dir, 1).expect("opens");
    let (mut pairs, mut wins, mut gain) = (0, 0, 0.0);
    // 24 scenes: 12 left a sign test too little power once a change of the pile generator
    // moved which scenes these are (9 of 12 then, 10 needed).
    for seed in HELD_OUT..HELD_OUT + 24 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let (Some(g), Some(u)) = (
            sample_scores(&mut guided, &catalogue, &scene, 0),
            sample_scores(&mut plain, &catalogue, &scene, 0),
        ) else {
            continue;
        };
        pairs += 1;
        wins += usize::from(g > u);
        gain += g - u;
    }
    assert!(pairs >= 12, "only {pairs} scenes were perceived and sampled");
    let needed = sign_test_wins(pairs, 0.05);
    assert!(
        wins >= needed && gain > 0.0,
        "guidance won {wins} of {pairs} scenes ({needed} needed), mean gain {}",
        gain / pairs as f64
    );
}

/// The fewest wins of `n` paired trials that a one-sided sign test accepts at level `alpha`:
/// the smallest k with P(X >= k) <= alpha for X ~ Binomial(n, 1/2).
fn sign_test_wins(n: usize, alpha: f64) -> usize {
    let choose = |n: usize, k: usize| (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64);
    let tail = |k: usize| (k..=n).map(|j| choose(n, j)).sum::<f64>() / 2f64.powi(n as i32);
    (0..=n).find(|&k| tail(k) <= alpha).unwrap_or(n + 1)
}

#[test]
fn the_sign_test_threshold_matches_the_binomial_table() {
    // P(X >= k) for Binomial(n, 1/2): 6 of 6 is 0.016, 9 of 10 0.011 (8 of 10 0.055), 17 of 24 0.032.
    assert_eq!(sign_test_wins(6, 0.05), 6);
    assert_eq!(sign_test_wins(10, 0.05), 9);
    assert_eq!(sign_test_wins(12, 0.05), 10);
    assert_eq!(sign_test_wins(24, 0.05), 17);
}

#[test]
fn samples_are_valid_poses_in_the_reorientation_area() {
    let catalogue = Catalogue::builtin();
    let mut planner =
        LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &models_dir(), 1).expect("opens");
    let [[x0, x1], [y0, y1]] = world::layout::REORIENT_AREA;
    let (mut n, mut inside) = (0, 0);
    for seed in HELD_OUT..HELD_OUT + 6 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let frame = scene.camera_frame(&catalogue);
        let task = &scene.tasks[0];
        let Ok(belief) =
            simworld::oracle_belief(&catalogue, &scene, task, &frame, &mut ChaCha8Rng::seed_from_u64(0))
        else {
            continue;
        };
        let ctx = PlanContext {
            catalogue: &catalogue,
            belief: &belief,
            prompt: &task.prompt,
            frame: &frame,
            oracle_target: Some(task.target_class),
        };
        let poses = planner.propose(&ctx, &mut ChaCha8Rng::seed_from_u64(1));
        let Some(s) = planner.last.as_ref().and_then(|l| l.samples.as_ref()) else { continue };
        assert_eq!(s.poses.len(), planner.ranker.sampler.samples);
        assert!(poses.len() <= planner.ranker.sampler.keep);
        // The poses proposed rest on the table inside the area, whatever the samples' xy.
        for p in &poses {
            let t = p.translation;
            assert!((x0..=x1).contains(&t.x) && (y0..=y1).contains(&t.y), "proposed at {t:?}");
        }
        for q in &s.poses {
            let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
            assert!((norm - 1.0).abs() < 1e-4 && q[6] >= 0.0 && q.iter().all(|v| v.is_finite()), "{q:?}");
            n += 1;
            let m = 0.05;
            inside += usize::from(q[0] >= x0 - m && q[0] <= x1 + m && q[1] >= y0 - m && q[1] <= y1 + m);
        }
    }
    assert!(n >= 120, "{n} samples");
    assert!(inside * 10 >= n * 9, "{inside} of {n} samples in the reorientation area (5 cm margin)");
}

/// ReorientBot on held-out scenes with a wood block laid across the middle of the reorientation
/// area as an obstacle it believes in: no pose it proposes has its footprint on the block, at
/// most three poses per pick grasp, every pose paired with a grasp the belief holds.
#[test]
fn reorientbot_keeps_three_poses_per_grasp_clear_of_a_known_obstacle() {
    use episode::belief::Obstacle;
    use world::{ObjectClass, PlacedObject};
    let catalogue = Catalogue::builtin();
    let mut bot = LearnedPlanner::open(Kind::ReorientBot, &models_dir(), 1).expect("opens");
    let block = PlacedObject {
        class: ObjectClass::WoodBlock,
        pose: math::Pose::from_translation(math::Vector::new(0.5, -0.4, world::layout::TABLE_TOP_Z + 0.05)),
    };
    let block_box = catalogue.model(block.class).world_aabb(block.pose);
    let mut proposed = 0;
    for seed in HELD_OUT..HELD_OUT + 4 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let frame = scene.camera_frame(&catalogue);
        let task = &scene.tasks[0];
        let Ok(mut belief) =
            simworld::oracle_belief(&catalogue, &scene, task, &frame, &mut ChaCha8Rng::seed_from_u64(0))
        else {
            continue;
        };
        belief.obstacles.push(Obstacle::object(catalogue.model(block.class), block.pose));
        let ctx = PlanContext {
            catalogue: &catalogue,
            belief: &belief,
            prompt: &task.prompt,
            frame: &frame,
            oracle_target: Some(task.target_class),
        };
        let poses = bot.propose(&ctx, &mut ChaCha8Rng::seed_from_u64(1));
        let Some(paired) = bot.paired_picks() else { continue };
        assert_eq!(paired.len(), poses.len());
        assert!(poses.len() <= 3 * belief.picks.len() && poses.len() <= bot.budget());
        let model = catalogue.model(task.target_class);
        for (p, g) in poses.iter().zip(&paired) {
            let fp = model.world_aabb(*p);
            let clear = fp.maxs.x < block_box.mins.x
                || fp.mins.x > block_box.maxs.x
                || fp.maxs.y < block_box.mins.y
                || fp.mins.y > block_box.maxs.y;
            assert!(clear, "scene {seed}: a pose's footprint {fp:?} meets the block {block_box:?}");
            assert!(belief.picks.contains(g));
        }
        for g in &belief.picks {
            assert!(paired.iter().filter(|p| *p == g).count() <= 3);
        }
        proposed += usize::from(!poses.is_empty());
    }
    assert!(proposed >= 2, "ReorientBot proposed poses in {proposed} of 4 scenes");
}

/// A perception result for `scene`'s task 0 whose mask logits are `logit(pixel)`; everything
/// the pose estimate does not read is left empty.
fn perceived_with_logits(scene: &Scene, logits: Vec<f32>) -> Perceived {
    let (mask, mask_pixels) = mask_above(&logits, 0.0);
    let task = &scene.tasks[0];
    Perceived {
        target: Some(task.target_class),
        confidence: 1.0,
        predicted: task.target_class,
        level: task.level,
        face: task.face,
        mask,
        mask_pixels,
        mask_logits: logits,
        mask_threshold: 0.0,
        phi: Vec::new(),
        heightmap: Vec::new(),
        placement: None,
        reason: None,
        reading: planner::grounding::Reading {
            referent: Some(planner::grounding::Referent::Named(task.target_class)),
            level: task.level,
            face: task.face,
            object_similarity: 1.0,
            object_words: task.target_class.spoken_name().into(),
        },
        asked: task.prompt.clone(),
    }
}

/// Logits for task 0 of `scene`: `core` on the target's pixels, `spill` on the neighbours'
/// pixels within 30 px of the target's bounding box, -5 elsewhere.
fn spilled_logits(scene: &Scene, frame: &world::render::RgbdFrame, core: f32, spill: f32) -> Vec<f32> {
    let task = &scene.tasks[0];
    let width = frame.camera.intrinsics.width as usize;
    let truth = mask_of_segment(&frame.segmentation, segment_of_pile_object(task.target_index));
    let (us, vs): (Vec<usize>, Vec<usize>) =
        truth.iter().enumerate().filter(|&(_, &m)| m).map(|(i, _)| (i % width, i / width)).unzip();
    let (Some(&u0), Some(&u1), Some(&v0), Some(&v1)) =
        (us.iter().min(), us.iter().max(), vs.iter().min(), vs.iter().max())
    else {
        return vec![-5.0; truth.len()];
    };
    let neighbours: Vec<u16> =
        (0..scene.objects.len()).filter(|&i| i != task.target_index).map(segment_of_pile_object).collect();
    (0..truth.len())
        .map(|i| {
            let (u, v) = (i % width, i / width);
            if truth[i] {
                core
            } else if (u0.saturating_sub(30)..=u1 + 30).contains(&u)
                && (v0.saturating_sub(30)..=v1 + 30).contains(&v)
                && neighbours.contains(&frame.segmentation[i])
            {
                spill
            } else {
                -5.0
            }
        })
        .collect()
}

/// The first of `scenes` held-out scenes whose first task's mask, spilled onto its neighbours,
/// gives an estimate `wanted` accepts: the scene, its frame and the perception with that mask.
fn spilled_case(
    catalogue: &Catalogue,
    estimator: &pose::Estimator,
    scenes: u64,
    wanted: impl Fn(&Result<pose::PoseEstimate, pose::PoseError>) -> bool,
) -> Option<(Scene, world::render::RgbdFrame, Perceived)> {
    (HELD_OUT..HELD_OUT + scenes).find_map(|seed| {
        let scene = Scene::generate(catalogue, seed).expect("scene");
        let frame = scene.camera_frame(catalogue);
        let p = perceived_with_logits(&scene, spilled_logits(&scene, &frame, 5.0, 1.0));
        let model = catalogue.model(scene.tasks[0].target_class);
        let r = estimator.estimate(model, &frame.rgb, &frame.depth, &p.mask, &frame.camera);
        wanted(&r).then_some((scene, frame, p))
    })
}

#[test]
fn a_mask_spilling_onto_its_neighbours_is_fitted_on_its_confident_core() {
    let catalogue = Catalogue::builtin();
    let estimator = pose::Estimator::new();
    // A held-out task whose spilled mask no pose explains (the case the cores are for).
    let spilled_case = spilled_case(&catalogue, &estimator, 20, |r| {
        matches!(r, Err(pose::PoseError::NoHypothesisConverged { .. }))
    });
    let (scene, frame, mut p) =
        spilled_case.expect("no held-out task of 20 where spill defeats the estimate");
    let task = &scene.tasks[0];
    let model = catalogue.model(task.target_class);
    let truth = mask_of_segment(&frame.segmentation, segment_of_pile_object(task.target_index));
    let e = estimate_target(&estimator, model, &frame.rgb, &frame.depth, &frame.camera, &mut p)
        .expect("the core is fitted");
    assert_eq!(p.mask_threshold, MASK_THRESHOLDS[1]);
    assert_eq!(p.mask, truth, "grasps are sampled on the fitted core");
    let error = (e.pose.translation - scene.objects[task.target_index].pose.translation).length();
    assert!(error < 0.01, "estimate {error} m from the truth (scene {})", scene.seed);

    // No core large enough: the error names the thresholds tried, and the mask is the one fitted
    // last (at -2, the same pixels as at 0 here).
    let mut p = perceived_with_logits(&scene, spilled_logits(&scene, &frame, 1.5, 1.0));
    let before = p.mask.clone();
    let err = estimate_target(&estimator, model, &frame.rgb, &frame.depth, &frame.camera, &mut p)
        .expect_err("nothing to fit");
    assert!(err.contains("thresholds 0, -2)") && err.contains("converged"), "{err}");
    assert_eq!((p.mask, p.mask_threshold), (before, MASK_THRESHOLDS[3]));
}

#[test]
fn relative_references_are_resolved_by_naming_each_class_and_checking_its_pose() {
    let catalogue = Catalogue::builtin();
    let manifest = models::Manifest::load(&models_dir()).expect("manifest");
    let mut sight = planner::Sight::open(&manifest, 1).expect("models");
    let (mut tried, mut network_right, mut sight_right) = (0, 0, 0);
    for seed in HELD_OUT..HELD_OUT + 12 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let frame = scene.camera_frame(&catalogue);
        let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
        for task in scene.tasks.iter().filter(|t| t.reference != Reference::Name) {
            tried += 1;
            let alone = sight
                .perceiver
                .perceive(&frame.rgb, &frame.depth, &frame.camera, &task.prompt, &shelf, &catalogue)
                .expect("runs");
            network_right += usize::from(alone.target == Some(task.target_class));
            let seen = sight
                .see(&frame.rgb, &frame.depth, &frame.camera, &task.prompt, &shelf, &catalogue)
                .expect("runs");
            // A chosen class always comes with the pose that confirmed it.
            assert_eq!(seen.estimate.is_some(), seen.reason.is_none(), "{:?}", seen.reason);
            if seen.estimate.is_some() {
                sight_right += usize::from(seen.perceived.target == Some(task.target_class));
            } else {
                assert!(
                    seen.reason.as_deref().is_some_and(|r| r.contains("matched none of")),
                    "{:?}",
                    seen.reason
                );
            }
        }
    }
    eprintln!("relative references: by name {sight_right}, the network alone {network_right} of {tried}");
    assert!(tried >= 8, "{tried} relative tasks");
    // On these template sentences the network alone, asked "the heaviest object", is as good;
    // on paraphrases and with absent objects naming each class is the better (the validation
    // phrasings: 38 of 40 against 31 of 40, docs/evaluation.md "Language").
    assert!(
        sight_right + 1 >= network_right,
        "by name {sight_right}, the network alone {network_right} of {tried}"
    );
    assert!(sight_right * 4 >= tried * 3, "by name {sight_right} of {tried}");
}

#[test]
fn a_spilled_mask_the_pose_explains_poorly_is_fitted_on_its_core_too() {
    let catalogue = Catalogue::builtin();
    let estimator = pose::Estimator::new();
    // A held-out task whose spilled mask a pose fits but explains less than MIN_PRESENT_IOU of
    // (the right class of "the heaviest object" was refused that way).
    let poorly_explained = spilled_case(&catalogue, &estimator, 40, |r| {
        r.as_ref().is_ok_and(|e| e.mask_iou < planner::MIN_PRESENT_IOU)
    });
    let (scene, frame, mut p) =
        poorly_explained.expect("no held-out task of 40 where spill leaves the estimate poorly explained");
    let task = &scene.tasks[0];
    let model = catalogue.model(task.target_class);
    let truth = mask_of_segment(&frame.segmentation, segment_of_pile_object(task.target_index));
    let e = estimate_target(&estimator, model, &frame.rgb, &frame.depth, &frame.camera, &mut p)
        .expect("an estimate");
    assert!(e.mask_iou >= planner::MIN_PRESENT_IOU, "IoU {} (scene {})", e.mask_iou, scene.seed);
    assert_eq!(p.mask_threshold, MASK_THRESHOLDS[1]);
    assert_eq!(p.mask, truth, "grasps are sampled on the fitted core");
    let error = (e.pose.translation - scene.objects[task.target_index].pose.translation).length();
    assert!(error < 0.01, "estimate {error} m from the truth (scene {})", scene.seed);
}

/// Every kind of generator sentence reads as what it was filled in with (a third of
/// `sample_of_phrases`: each template, object and reference, with every level and face among
/// them, in words that vary with them), and a few ways of saying the same read the same.
#[test]
fn instructions_read_as_what_they_ask() {
    use planner::grounding::{Extreme, Referent};
    let mut p = perceiver();
    let mut read = 0;
    let sample = scene::task::sample_of_phrases();
    let per_template = sample.len() / world::instruction::TEMPLATES.len();
    // A third, the third shifting from one template to the next, so every object, level and
    // face combination is among them.
    for (_, said) in sample.into_iter().enumerate().filter(|(k, _)| (k + k / per_template).is_multiple_of(3))
    {
        let r = p.read(&said.sentence).expect("reads");
        let asked = match said.reference {
            Reference::Name => Referent::Named(said.class),
            Reference::Heaviest => Referent::Extreme(Extreme::Heaviest),
            Reference::Lightest => Referent::Extreme(Extreme::Lightest),
        };
        assert_eq!(
            (r.referent, r.level, r.face),
            (Some(asked), said.level, said.face),
            "{:?}",
            said.sentence
        );
        read += 1;
    }
    assert!(read >= 700, "{read} sentences");
    use world::ObjectClass as C;
    for (sentence, referent, level, face) in [
        (
            "can you shelve the box of crackers up high with the label turned to the right",
            Some(Referent::Named(C::CrackerBox)),
            Level::Top,
            Face::Right,
        ),
        (
            "jug on the middle one, turned backwards",
            Some(Referent::Named(C::PitcherBase)),
            Level::Middle,
            Face::Back,
        ),
        (
            "whichever is lightest on top, turned to its left",
            Some(Referent::Extreme(Extreme::Lightest)),
            Level::Top,
            Face::Left,
        ),
        (
            "the biggest object up high, facing left",
            Some(Referent::Extreme(Extreme::Largest)),
            Level::Top,
            Face::Left,
        ),
    ] {
        let r = p.read(sentence).expect("reads");
        assert_eq!((r.referent, r.level, r.face), (referent, level, face), "{sentence:?}");
        assert!(r.restated_for(C::SugarBox).starts_with("Reorient the sugar box to face"), "{r:?}");
    }
    let r = p.read("put the pear on the top shelf facing front").expect("reads");
    assert_eq!(r.referent, None, "{r:?}");
    assert!(r.object_similarity < planner::grounding::MIN_OBJECT_SIMILARITY, "{r:?}");
}

/// A relative reference's objects asked of two networks, one per core, get the answers one
/// network gives asked in turn.
#[test]
fn two_networks_answer_a_relative_reference_as_one_does() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, HELD_OUT + 3).expect("scene");
    let frame = scene.camera_frame(&catalogue);
    let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
    let prompt = "Place the heaviest object on the top shelf facing left";
    let m = models::Manifest::load(&models_dir()).expect("manifest");
    let mut one = perceiver();
    let mut two = perceiver().with_twin(models::SceneTask::open(&m, 1).expect("scene-task"));
    let classes = planner::by_property(planner::grounding::Extreme::Heaviest, &catalogue);
    let ask = |p: &mut Perceiver| {
        let reading = p.read(prompt).expect("reads");
        p.perceive_as_each(&frame.rgb, &frame.depth, &frame.camera, prompt, &reading, &classes)
            .expect("perceives")
            .into_iter()
            .map(|p| p.placed(&shelf, &catalogue))
            .collect::<Vec<_>>()
    };
    let (a, b) = (ask(&mut one), ask(&mut two));
    assert_eq!(a.len(), classes.len());
    for ((a, b), class) in a.iter().zip(&b).zip(&classes) {
        assert_eq!(
            (a.target, &a.asked, &a.mask_logits, &a.phi),
            (b.target, &b.asked, &b.mask_logits, &b.phi),
            "{class:?}"
        );
    }
}

/// A relative reference's answers are placed only when asked about: placed on an empty shelf
/// each class the network found gets its spot, and on a shelf whose level has no room left the
/// same answers are refused with the reason.
#[test]
fn a_relative_reference_is_placed_when_asked_and_refused_where_the_shelf_is_full() {
    let catalogue = Catalogue::builtin();
    let scene = Scene::generate(&catalogue, HELD_OUT + 3).expect("scene");
    let frame = scene.camera_frame(&catalogue);
    let prompt = "Place the heaviest object on the top shelf facing left";
    let mut p = perceiver();
    let classes = planner::by_property(planner::grounding::Extreme::Heaviest, &catalogue);
    let reading = p.read(prompt).expect("reads");
    let unplaced = p
        .perceive_as_each(&frame.rgb, &frame.depth, &frame.camera, prompt, &reading, &classes)
        .expect("perceives");
    let mut full = Shelf::empty();
    for class in world::ObjectClass::ALL {
        while full.place(&catalogue, class, Level::Top, Face::Left).is_ok() {}
    }
    let mut accepted = 0;
    for (u, class) in unplaced.into_iter().zip(&classes) {
        let (empty, refused) = (u.clone().placed(&Shelf::empty(), &catalogue), u.placed(&full, &catalogue));
        if empty.target.is_none() {
            assert_eq!(refused.target, None, "{class:?}");
            continue;
        }
        accepted += 1;
        assert!(empty.placement.is_some(), "{class:?}: accepted without a spot");
        assert_eq!((refused.target, refused.placement), (None, None), "{class:?}");
        let why = refused.reason.unwrap_or_default();
        assert!(why.contains("no free spot") && why.contains("top"), "{class:?}: {why}");
    }
    assert!(accepted > 0, "the network found none of the classes by name");
}

/// Logits for pile object `index` of `scene`: `core` on the part of its pixels in the upper
/// half of its image rows, `rest` on the others, -5 elsewhere. The test is the world here: it
/// draws the network's logits from the render's segmentation.
fn core_logits(frame: &world::render::RgbdFrame, index: usize, core: f32, rest: f32) -> Vec<f32> {
    let width = frame.camera.intrinsics.width as usize;
    let truth = mask_of_segment(&frame.segmentation, segment_of_pile_object(index));
    let rows: Vec<usize> = truth.iter().enumerate().filter(|&(_, &m)| m).map(|(i, _)| i / width).collect();
    let middle = (rows.iter().min().unwrap_or(&0) + rows.iter().max().unwrap_or(&0)) / 2;
    (0..truth.len())
        .map(|i| {
            if !truth[i] {
                -5.0
            } else if i / width <= middle {
                core
            } else {
                rest
            }
        })
        .collect()
}

#[test]
fn a_mask_on_a_part_of_a_box_does_not_pass_for_a_smaller_box() {
    let catalogue = Catalogue::builtin();
    let estimator = pose::Estimator::new();
    // The rival the presence check names for `class`'s fit to the mask above 0 of `logits`.
    let rival = |frame: &world::render::RgbdFrame, class, fit: &pose::PoseEstimate, logits: &[f32]| {
        let (mask, _) = mask_above(logits, 0.0);
        let (rgb, depth, camera) = (&frame.rgb, &frame.depth, &frame.camera);
        planner::better_model(&estimator, class, fit, (&mask, logits), rgb, depth, camera, &catalogue)
    };
    // A box in view whose half, drawn alone, a smaller model of its colours explains better.
    let case = (HELD_OUT..HELD_OUT + 40).find_map(|seed| {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let frame = scene.camera_frame(&catalogue);
        let index = (0..scene.objects.len()).find(|&i| {
            matches!(scene.objects[i].class, world::ObjectClass::SugarBox | world::ObjectClass::CrackerBox)
                && scene.visible[i] > 0.95
        })?;
        let class = scene.objects[index].class;
        let half = core_logits(&frame, index, 3.0, -5.0);
        let (mask, _) = mask_above(&half, 0.0);
        let fit = estimator
            .estimate(catalogue.model(class), &frame.rgb, &frame.depth, &mask, &frame.camera)
            .ok()?;
        let named = rival(&frame, class, &fit, &half)?;
        Some((scene, frame, index, class, mask, fit, named))
    });
    let (scene, frame, index, class, mask, fit, named) =
        case.expect("no box of 40 held-out scenes whose half passes for a smaller box");
    // The network's weaker logits reach the rest of the box: only the box's model fits that.
    let loose = core_logits(&frame, index, 3.0, -1.0);
    assert_eq!(mask_above(&loose, 0.0).0, mask, "the mask fitted is the same");
    assert_eq!(rival(&frame, class, &fit, &loose), None, "scene {} object {index}: {named}", scene.seed);
}

#[test]
fn pick_grasps_lie_on_the_fitted_object_where_its_mask_spills_onto_a_neighbour() {
    let catalogue = Catalogue::builtin();
    // The test is the world: the target's true pose stands for a right fit, and the mask
    // drawn for it spills onto the neighbours beside it.
    let on = |model: &world::ObjectModel, pose: &math::Pose, p: math::Vector| {
        episode::belief::explained_by(model, pose, p, 0.01)
    };
    let mut spilled_scenes = 0;
    for seed in HELD_OUT..HELD_OUT + 10 {
        let scene = Scene::generate(&catalogue, seed).expect("scene");
        let frame = scene.camera_frame(&catalogue);
        let task = &scene.tasks[0];
        let model = catalogue.model(task.target_class);
        let pose = scene.objects[task.target_index].pose;
        let (mask, _) = mask_above(&spilled_logits(&scene, &frame, 5.0, 1.0), 0.0);
        let truth = mask_of_segment(&frame.segmentation, segment_of_pile_object(task.target_index));
        if mask.iter().zip(&truth).filter(|&(&m, &t)| m && !t).count() < 200 {
            continue;
        }
        spilled_scenes += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (picks, _) =
            planner::grasps_for(&frame.depth, &frame.camera, &mask, model, &pose, &task.placement, &mut rng)
                .expect("grasps");
        let off: Vec<_> = picks.iter().filter(|g| !on(model, &math::Pose::IDENTITY, g.point)).collect();
        assert!(off.is_empty(), "scene {seed}: {} of {} pick grasps off the target", off.len(), picks.len());
    }
    assert!(spilled_scenes >= 3, "{spilled_scenes} of 10 held-out scenes with a spill of 200 pixels");
}
