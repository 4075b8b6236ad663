//! Message builders shared by the tests.

use msgs::{
    Execution, GraspSet, Header, MotionPlan, Observation, Outcome, PoseBatch, RgbdFrame, SceneTask,
    SceneTruth, TaskPrompt, Text, Topic,
};
use record::Message;

/// Deterministic bytes that zstd cannot squeeze, so frames fill chunks as real ones do.
pub fn noise(seed: u64, out: &mut [u8]) {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    for b in out {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *b = (x >> 33) as u8;
    }
}

/// Timestamps as a stage would set them: capture, start, end.
fn stamp(h: &mut Header, t: u64) {
    h.capture_ns = t;
    h.stage_start_ns = t + 100;
    h.stage_end_ns = t + 200;
}

pub fn frame(episode: u64, t: u64) -> Box<RgbdFrame> {
    let mut f = msgs::zeroed::<RgbdFrame>();
    f.header = Header::new(Topic::RgbdFrame, episode, 0, 11 + episode, t);
    stamp(&mut f.header, t);
    f.intrinsics = [300.0, 300.0, 160.0, 120.0];
    f.camera_pose = [0.5, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0];
    noise(episode, &mut f.rgb);
    for (i, d) in f.depth.iter_mut().enumerate() {
        *d = 0.8 + (i % 97) as f32 * 1e-3 + episode as f32 * 1e-4;
    }
    f
}

pub fn prompt(episode: u64, t: u64) -> Box<TaskPrompt> {
    let mut p = msgs::zeroed::<TaskPrompt>();
    p.header = Header::new(Topic::TaskPrompt, episode, 0, 0, t);
    stamp(&mut p.header, t);
    p.prompt = Text::new("prompt", "reorient the sugar box to face right and put it on the middle shelf")
        .expect("fits");
    p.shelf_count = 1;
    p.shelf_class[0] = 3;
    p.shelf_pose[0] = [0.0, 0.6, 0.3, 0.0, 0.0, 0.0, 1.0];
    p
}

pub fn truth(episode: u64, t: u64) -> Box<SceneTruth> {
    let mut s = msgs::zeroed::<SceneTruth>();
    s.header = Header::new(Topic::SceneTruth, episode, 0, 0, t);
    stamp(&mut s.header, t);
    s.scene_seed = 1000 + episode;
    s.task_index = 2;
    s
}

pub fn scene_task(episode: u64, t: u64) -> Box<SceneTask> {
    let mut s = msgs::zeroed::<SceneTask>();
    s.header = Header::new(Topic::SceneTask, episode, 0, 0, t);
    stamp(&mut s.header, t + 1_000);
    s.target_class = 4;
    s.confidence = 0.9;
    s.object_pose = [0.5, 0.05, 0.1, 0.0, 0.0, 0.0, 1.0];
    for (i, h) in s.heightmap.iter_mut().enumerate() {
        *h = (i % 128) as f32 * 1e-3;
    }
    for (i, m) in s.mask.iter_mut().enumerate() {
        *m = u8::from(i % 5 == 0);
    }
    s
}

pub fn grasps(episode: u64, t: u64) -> Box<GraspSet> {
    let mut g = msgs::zeroed::<GraspSet>();
    g.header = Header::new(Topic::GraspSet, episode, 0, 0, t);
    stamp(&mut g.header, t + 2_000);
    g.pick_count = msgs::fill("pick", &mut g.pick, &[[0.01, 0.02, 0.03, 0.0, 0.0, 1.0]; 5]).expect("fits");
    g.place_count = msgs::fill("place", &mut g.place, &[[0.0, 0.0, -0.05, 0.0, 0.0, -1.0]; 3]).expect("fits");
    g
}

pub fn poses(episode: u64, t: u64) -> Box<PoseBatch> {
    let mut b = msgs::zeroed::<PoseBatch>();
    b.header = Header::new(Topic::PoseBatch, episode, 0, 77, t);
    stamp(&mut b.header, t + 3_000);
    b.count = 10;
    for (i, p) in b.poses.iter_mut().take(10).enumerate() {
        *p = [0.4 + i as f32 * 0.01, -0.1, 0.05, 0.0, 0.0, 0.6, 0.8];
    }
    b.m1[0] = 0.8;
    b
}

pub fn outcome(episode: u64, t: u64) -> Box<Outcome> {
    let mut o = msgs::zeroed::<Outcome>();
    o.header = Header::new(Topic::Outcome, episode, 0, 0, t);
    stamp(&mut o.header, t + 4_000);
    o.success = 1;
    o.place_success = 1;
    o.candidates_tried = 2;
    o.reorientations = 2;
    o.planning_ms = 812.5;
    o.failure = Text::new("failure", "").expect("fits");
    o
}

/// The robot's request: a two-waypoint path with the suction on at its end.
pub fn motion_plan(episode: u64, t: u64) -> Box<MotionPlan> {
    let mut m = msgs::zeroed::<MotionPlan>();
    m.header = Header::new(Topic::MotionPlan, episode, 0, 0, t);
    stamp(&mut m.header, t + 3_500);
    m.request = msgs::request::EXECUTE;
    m.segment_count = msgs::fill(
        "segments",
        &mut m.segments,
        &[[msgs::segment::PATH, 0, 2], [msgs::segment::SUCTION_ON, 0, 0]],
    )
    .expect("fits");
    m.waypoint_count =
        msgs::fill("waypoints", &mut m.waypoints, &[[0.0, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]; 2]).expect("fits");
    m.planning_ms = 90.0;
    m
}

/// The world's answer to it.
pub fn execution(episode: u64, t: u64) -> Box<Execution> {
    let mut e = msgs::zeroed::<Execution>();
    e.header = Header::new(Topic::Execution, episode, 0, 0, t);
    stamp(&mut e.header, t + 3_600);
    e.joints = [0.0, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8];
    e.final_pose = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    e
}

/// A frame the robot asked for after a release.
pub fn observation(episode: u64, t: u64) -> Box<Observation> {
    let mut o = msgs::zeroed::<Observation>();
    o.header = Header::new(Topic::Observation, episode, 0, 0, t);
    stamp(&mut o.header, t + 3_700);
    o.step = 1;
    o.intrinsics = [300.0, 300.0, 160.0, 120.0];
    o.camera_pose = [0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0];
    noise(episode + 100, &mut o.rgb);
    o
}

/// One episode's messages, one of each topic, logged 50 ns after each stage ended.
pub fn episode(episode: u64, t: u64) -> Vec<Message> {
    fn m<T: msgs::Message>(msg: &T) -> Message {
        Message::encode(msg, msg.header().stage_end_ns + 50)
    }
    vec![
        m(&*frame(episode, t)),
        m(&*prompt(episode, t)),
        m(&*truth(episode, t)),
        m(&*scene_task(episode, t)),
        m(&*grasps(episode, t)),
        m(&*poses(episode, t)),
        m(&*motion_plan(episode, t)),
        m(&*execution(episode, t)),
        m(&*observation(episode, t)),
        m(&*outcome(episode, t)),
    ]
}

pub fn metadata() -> Vec<(String, String)> {
    [("planner", "reorientdiff"), ("launch", "launch.toml"), ("seed_base", "42")]
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .to_vec()
}
