//! The robot and the world as the graph runs them, joined without the transport: the robot
//! (`robot::act`) plans from the wire messages alone, the world stage executes, renders and
//! judges, and refuses what it cannot serve with a reason and a failed outcome.

use msgs::{
    GraspSet, Header, MotionPlan, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Topic,
};
use pipeline::robot::{Inputs, act};
use pipeline::stages::{Perception, Sampler, grasp_set};
use planner::{Kind, Ranker, Sight};
use scene::Scene;
use simworld::camera::{render_frame, scene_truth, task_prompt};
use simworld::simulator::{Answered, DirectLink, Reply, WorldStage};
use world::Catalogue;

/// Held-out scene seeds: the committed models were trained on seeds below 2560.
const HELD_OUT: u64 = 60_001;
const EPISODE: u64 = 1;
const SEED: u64 = 7;

/// One episode's messages, as the upstream stages publish them.
struct Messages {
    frame: Box<RgbdFrame>,
    prompt: Box<TaskPrompt>,
    truth: Box<SceneTruth>,
    task: Box<SceneTask>,
    grasps: Box<GraspSet>,
    batch: Box<PoseBatch>,
}

fn messages(cat: &Catalogue, scene: &Scene, task_index: usize) -> Messages {
    let dir = models::env_models_dir();
    let m = models::Manifest::load(&dir).expect("manifest");
    let kind = Kind::ReorientDiff { guided: true };
    let mut perception =
        Perception { sight: Sight::open(&m, 1).expect("sight"), catalogue: Catalogue::builtin() };
    let mut sampler =
        Sampler { ranker: Ranker::open(kind, &m, 1).expect("ranker"), catalogue: Catalogue::builtin() };
    let mut frame = msgs::zeroed::<RgbdFrame>();
    let mut prompt = msgs::zeroed::<TaskPrompt>();
    let mut truth = msgs::zeroed::<SceneTruth>();
    render_frame(cat, scene, &scene::Conditions::ideal(), &mut frame, &mut Vec::new()).expect("frame");
    task_prompt(scene, task_index, &mut prompt).expect("prompt");
    scene_truth(scene, task_index, &mut truth).expect("truth");
    truth.header = Header::new(Topic::SceneTruth, EPISODE, 0, SEED, 0);
    let mut task = msgs::zeroed::<SceneTask>();
    perception.run(&frame, &prompt, &mut task).expect("perception");
    task.header = Header::new(Topic::SceneTask, EPISODE, 0, SEED, 0);
    let mut grasps = msgs::zeroed::<GraspSet>();
    grasp_set(cat, &frame, &task, SEED, &mut grasps).expect("grasps");
    grasps.header = Header::new(Topic::GraspSet, EPISODE, 0, SEED, 0);
    let mut batch = msgs::zeroed::<PoseBatch>();
    sampler.run(&task, &grasps, SEED, &mut batch).expect("sampler");
    batch.header = Header::new(Topic::PoseBatch, EPISODE, 0, SEED, 0);
    Messages { frame, prompt, truth, task, grasps, batch }
}

/// A request's bytes, its measured planning time aside.
fn request_bytes(m: &MotionPlan) -> Vec<u8> {
    let mut copy = msgs::zeroed::<MotionPlan>();
    msgs::copy_checked(&mut *copy, msgs::bytes_of(m));
    copy.planning_ms = 0.0;
    msgs::bytes_of(&*copy).to_vec()
}

fn answer_bytes(a: &Answered) -> Vec<u8> {
    match a {
        Answered::Execution(e) => msgs::bytes_of(&**e).to_vec(),
        Answered::Frame(f) => {
            f.depth.iter().flat_map(|d| d.to_le_bytes()).chain(f.rgb.iter().copied()).collect()
        }
    }
}

fn inputs(m: &Messages) -> Inputs<'_> {
    Inputs { frame: &m.frame, prompt: &m.prompt, task: &m.task, grasps: &m.grasps, batch: &m.batch }
}

fn failure(o: &Outcome) -> String {
    o.failure.as_str("outcome.failure").expect("utf-8").to_string()
}

/// Runs the robot on `m` against a world holding `scene` (the truth, perhaps not the one `m`
/// was made from): the requests and answers, as bytes, and the outcome.
fn episode_against(
    cat: &Catalogue,
    m: &Messages,
    scene: &Scene,
    task_index: usize,
) -> (Vec<Vec<u8>>, Vec<Vec<u8>>, Box<Outcome>) {
    let mut stage = WorldStage::new(cat, world::Realism::Ideal);
    stage.begin_scene(EPISODE, scene, task_index, SEED).expect("world");
    let mut link = DirectLink::new(&mut stage, m.task.header);
    act(cat, Kind::ReorientDiff { guided: true }, &inputs(m), &mut link).expect("the episode ends");
    let outcome = link.outcome.take().expect("an outcome");
    (
        link.requests.iter().map(|r| request_bytes(r)).collect(),
        link.answers.iter().map(answer_bytes).collect(),
        outcome,
    )
}

#[test]
fn the_robot_acts_through_the_world_stage_and_repeats_exactly() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let m = messages(&cat, &scene, 0);
    let mut stage = WorldStage::new(&cat, world::Realism::Ideal);
    stage.begin(&m.truth).expect("world from the truth message");
    let mut link = DirectLink::new(&mut stage, m.task.header);
    act(&cat, Kind::ReorientDiff { guided: true }, &inputs(&m), &mut link).expect("the episode ends");
    let requests: Vec<Vec<u8>> = link.requests.iter().map(|r| request_bytes(r)).collect();
    let a = link.outcome.take().expect("an outcome");
    assert!(requests.len() >= 2, "at least one plan executed and the finish");
    let name = failure(&a);
    assert!(
        a.success == 1 || episode::Failure::by_name(&name).is_some(),
        "a failed outcome names its cause: {name:?}"
    );
    let (requests_b, _, b) = episode_against(&cat, &m, &scene, 0);
    assert!(requests == requests_b, "the robot's requests do not repeat");
    let (mut oa, mut ob) = (*a, *b);
    (oa.planning_ms, ob.planning_ms) = (0.0, 0.0);
    assert!(msgs::bytes_of(&oa) == msgs::bytes_of(&ob), "the outcome does not repeat, timing aside");
}

#[test]
fn truth_changed_after_the_frame_changes_nothing_the_robot_plans() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let m = messages(&cat, &scene, 0);
    // After the frame: every pile object, the target too, 3 cm further along x.
    let mut moved = scene.clone();
    for o in &mut moved.objects {
        o.pose =
            math::Pose::from_parts(o.pose.translation + math::Vector::new(0.03, 0.0, 0.0), o.pose.rotation);
    }
    let (requests, answers, _) = episode_against(&cat, &m, &scene, 0);
    let (requests_moved, answers_moved, _) = episode_against(&cat, &m, &moved, 0);
    assert!(
        requests[0] == requests_moved[0],
        "the first plan changed: it is made before the world says anything"
    );
    // Every request is the same until the world's answers differ: the robot learns of the move
    // only through what it is told.
    let mut compared = 0;
    for i in 0..requests.len().min(requests_moved.len()) {
        assert_eq!(
            requests[i], requests_moved[i],
            "request {i} changed with no change in what the robot was told"
        );
        compared += 1;
        if answers.get(i) != answers_moved.get(i) {
            break;
        }
    }
    assert!(compared >= 1);
}

/// A request of `kind` for `episode`.
fn request(episode: u64, kind: u32) -> Box<MotionPlan> {
    let mut m = msgs::zeroed::<MotionPlan>();
    m.header = Header::new(Topic::MotionPlan, episode, 0, SEED, 0);
    m.request = kind;
    m
}

fn refused(reply: Reply) -> String {
    match reply {
        Reply::Execution(e) => {
            assert_eq!(e.status, msgs::status::REFUSED);
            e.failure.as_str("execution.failure").expect("utf-8").to_string()
        }
        _ => panic!("refused with an execution answer"),
    }
}

#[test]
fn the_world_refuses_what_it_cannot_serve_by_name_and_fails_the_outcome() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let mut stage = WorldStage::new(&cat, world::Realism::Ideal);
    stage.begin_scene(EPISODE, &scene, 0, SEED).expect("world");

    // A plan for an episode the world holds no scene of.
    let why = refused(stage.handle(&request(EPISODE + 1, msgs::request::EXECUTE)));
    assert!(why.contains("no scene for episode 2"), "{why}");
    let Reply::Outcome(o) = stage.handle(&request(EPISODE + 1, msgs::request::FINISH)) else {
        panic!("a finish is answered with an outcome");
    };
    assert_eq!((o.success, failure(&o).as_str()), (0, "world_refused"));

    // A trajectory outside the joint limits: joint 4 of the Panda bends between -3.07 and -0.07.
    let mut bad = request(EPISODE, msgs::request::EXECUTE);
    bad.waypoint_count = 2;
    bad.waypoints[0] = robot::panda::HOME;
    bad.waypoints[1] = robot::panda::HOME;
    bad.waypoints[1][3] = 0.5;
    bad.segment_count = 1;
    bad.segments[0] = [msgs::segment::PATH, 0, 2];
    let why = refused(stage.handle(&bad));
    assert!(why.contains("waypoint 1, joint 4") && why.contains("outside the limits"), "{why}");

    // Waypoints that were not sent, a segment kind that does not exist.
    bad.waypoints[1] = robot::panda::HOME;
    bad.segments[0] = [msgs::segment::PATH, 1, 5];
    assert!(refused(stage.handle(&bad)).contains("segment 0: waypoints 1..6 of 2 sent"));
    bad.segments[0] = [9, 0, 0];
    assert!(refused(stage.handle(&bad)).contains("kind 9"));

    // A frame from under the table, a request of no known kind.
    let mut look = request(EPISODE, msgs::request::LOOK);
    look.eye = [0.5, 0.0, -1.0];
    assert!(refused(stage.handle(&look)).contains("camera at"));
    assert!(refused(stage.handle(&request(EPISODE, 42))).contains("request 42"));

    // The episode still ends, failed: nothing was placed.
    let mut finish = request(EPISODE, msgs::request::FINISH);
    finish.failure = msgs::Text::new("failure", "world_refused").expect("fits");
    let Reply::Outcome(o) = stage.handle(&finish) else { panic!("an outcome") };
    assert_eq!((o.success, failure(&o).as_str()), (0, "world_refused"));
}

#[test]
fn a_robot_whose_world_has_no_scene_ends_with_a_refused_outcome() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let m = messages(&cat, &scene, 0);
    // The truth never arrived: every request is refused, and the finish gets a failed outcome.
    let mut stage = WorldStage::new(&cat, world::Realism::Ideal);
    let mut link = DirectLink::new(&mut stage, m.task.header);
    act(&cat, Kind::ReorientDiff { guided: true }, &inputs(&m), &mut link).expect("the episode ends");
    let o = link.outcome.take().expect("an outcome");
    assert_eq!((o.success, failure(&o).as_str()), (0, "world_refused"));
}

#[test]
fn an_episode_superseded_by_a_newer_truth_is_refused_and_publishes_no_outcome() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, HELD_OUT).expect("scene");
    let m = messages(&cat, &scene, 0);
    // The run moved on to a newer episode (camera replay gave this one up after a restart).
    let mut stage = WorldStage::new(&cat, world::Realism::Ideal);
    stage.begin_scene(EPISODE + 1, &scene, 0, SEED).expect("world");
    let mut link = DirectLink::new(&mut stage, m.task.header);
    let e = act(&cat, Kind::ReorientDiff { guided: true }, &inputs(&m), &mut link).expect_err("no outcome");
    assert!(e.contains("episode 1 was superseded by episode 2"), "{e}");
    assert!(link.outcome.is_none());
    for a in &link.answers {
        let Answered::Execution(x) = a else { panic!("a frame for a superseded episode") };
        assert_eq!(x.status, msgs::status::REFUSED);
    }
}
