//! The graph's stages chained in one process on wire messages: what the processes do, without
//! the transport. Every stage is deterministic from its input bytes.

use msgs::{GraspSet, Header, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Topic};
use pipeline::stages::{Perception, Sampler, Upstream, grasp_set};
use planner::{Kind, Ranker, Sight};
use scene::Scene;
use simworld::camera::{render_frame, scene_truth, task_prompt};
use simworld::oracle::Executor;
use world::Catalogue;

/// Held-out scene seeds: the committed models were trained on seeds below 2560.
const HELD_OUT: u64 = 60_001;

struct Stages {
    perception: Perception,
    sampler: Sampler,
    executor: Executor,
}

fn stages() -> Stages {
    let dir = models::env_models_dir();
    let m = models::Manifest::load(&dir).expect("manifest");
    let kind = Kind::ReorientDiff { guided: true };
    let ranker = Ranker::open(kind, &m, 1).expect("ranker");
    let budget = ranker.budget();
    Stages {
        perception: Perception { sight: Sight::open(&m, 1).expect("sight"), catalogue: Catalogue::builtin() },
        sampler: Sampler { ranker, catalogue: Catalogue::builtin() },
        executor: Executor {
            catalogue: Catalogue::builtin(),
            planner: kind.name(),
            budget,
            realism: world::Realism::Ideal,
        },
    }
}

struct Run {
    task: Box<SceneTask>,
    grasps: Box<GraspSet>,
    batch: Box<PoseBatch>,
    outcome: Box<Outcome>,
}

fn run(s: &mut Stages, seed: u64, task_index: usize, prompt: Option<&str>) -> Run {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, seed).expect("scene");
    let mut frame = msgs::zeroed::<RgbdFrame>();
    let mut p = msgs::zeroed::<TaskPrompt>();
    let mut truth = msgs::zeroed::<SceneTruth>();
    render_frame(&cat, &scene, &scene::Conditions::ideal(), &mut frame, &mut Vec::new()).expect("frame");
    task_prompt(&scene, task_index, &mut p).expect("prompt");
    if let Some(text) = prompt {
        p.prompt = msgs::Text::new("prompt", text).expect("fits");
    }
    scene_truth(&scene, task_index, &mut truth).expect("truth");
    truth.header = Header::new(Topic::SceneTruth, 1, 0, 7, 0);

    let mut task = msgs::zeroed::<SceneTask>();
    s.perception.run(&frame, &p, &mut task).expect("perception");
    task.header = Header::new(Topic::SceneTask, 1, 0, 7, 0);
    let mut grasps = msgs::zeroed::<GraspSet>();
    grasp_set(&cat, &frame, &task, 7, &mut grasps).expect("grasps");
    grasps.header = Header::new(Topic::GraspSet, 1, 0, 7, 0);
    let mut batch = msgs::zeroed::<PoseBatch>();
    s.sampler.run(&task, &grasps, 7, &mut batch).expect("sampler");
    batch.header = Header::new(Topic::PoseBatch, 1, 0, 7, 0);
    let up = Upstream { scene_task: task.header, grasp_set: grasps.header, pose_batch: *batch, reason: None };
    let mut outcome = msgs::zeroed::<Outcome>();
    let scene = s.executor.scene(&truth).expect("scene from the truth");
    s.executor.run(&scene, &truth, &up, 0, 0, &mut outcome).expect("episode");
    Run { task, grasps, batch, outcome }
}

#[test]
fn the_chain_runs_an_episode_and_repeats_it_exactly() {
    let mut s = stages();
    let a = run(&mut s, HELD_OUT, 0, None);
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let target = scene.tasks[0].target_class;
    let why = a.task.reason.as_str("reason").unwrap_or("?").to_string();
    assert_eq!(a.task.target_class, target.index() as i32, "perception finds the target: {why}");
    assert!(a.grasps.pick_count > 0 && a.grasps.place_count > 0);
    assert!(a.batch.count > 0 && a.batch.count as usize <= s.sampler.ranker.budget());
    // The batch is ranked by M1 * M2, best first.
    let score: Vec<f32> = (0..a.batch.count as usize).map(|i| a.batch.m1[i] * a.batch.m2[i]).collect();
    assert!(score.windows(2).all(|w| w[0] >= w[1] - 1e-6), "{score:?}");
    let b = run(&mut s, HELD_OUT, 0, None);
    assert_eq!(msgs::bytes_of(&*a.task), msgs::bytes_of(&*b.task));
    assert_eq!(msgs::bytes_of(&*a.grasps), msgs::bytes_of(&*b.grasps));
    assert_eq!(msgs::bytes_of(&*a.batch), msgs::bytes_of(&*b.batch));
    let (mut oa, mut ob) = (*a.outcome, *b.outcome);
    assert_eq!(oa.planning_ms.is_nan(), ob.planning_ms.is_nan());
    (oa.planning_ms, ob.planning_ms) = (0.0, 0.0);
    assert_eq!(msgs::bytes_of(&oa), msgs::bytes_of(&ob), "the outcome repeats, timing aside");
}

#[test]
fn no_target_flows_through_as_empty_messages() {
    let mut s = stages();
    let r = run(&mut s, HELD_OUT + 2, 0, Some("place the banana on the top shelf"));
    assert_eq!(r.task.target_class, -1);
    let reason = r.task.reason.as_str("reason").expect("utf-8");
    assert!(reason.contains("banana") || reason.contains("names no known object"), "{reason}");
    assert_eq!((r.grasps.pick_count, r.grasps.place_count, r.batch.count), (0, 0, 0));
}
