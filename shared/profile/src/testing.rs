//! Synthetic runs for the tests: episodes with chosen stage times, written by `record`.

use std::path::Path;

use msgs::{GraspSet, Header, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Text, Topic};
use record::{Kind, Message, Recorder, RecorderOptions};

/// One synthetic episode: absolute stage times in ns, `None` for a stage that never published.
#[derive(Clone, Debug)]
pub(crate) struct Episode {
    pub id: u64,
    pub capture_ns: u64,
    /// (start, end) per stage in pipeline order; the camera starts at the capture.
    pub stages: [Option<(u64, u64)>; 5],
    /// NaN: no plan.
    pub planning_ms: f64,
    pub success: bool,
    /// Perception found no target (grasps and poses then are empty).
    pub no_target: bool,
}

/// A plausible episode `id` captured at `capture_ns` whose stages take `work_ms` each, with
/// `wait_ms` before each stage after the camera.
pub(crate) fn episode(id: u64, capture_ns: u64, work_ms: [f64; 5], wait_ms: [f64; 5]) -> Episode {
    let ns = |ms: f64| (ms * 1e6).round() as u64;
    let mut t = capture_ns;
    let mut stages = [None; 5];
    for (i, stage) in stages.iter_mut().enumerate() {
        t += if i == 0 { 0 } else { ns(wait_ms[i]) };
        *stage = Some((t, t + ns(work_ms[i])));
        t += ns(work_ms[i]);
    }
    let (exec_start, _) = stages[4].unwrap_or((t, t));
    // The plan is ready 40% into the executor.
    let planning_ms = (exec_start - capture_ns) as f64 / 1e6 + 0.4 * work_ms[4];
    Episode { id, capture_ns, stages, planning_ms, success: true, no_target: false }
}

fn header(topic: Topic, e: &Episode, sequence: u64, (start, end): (u64, u64)) -> Header {
    Header {
        stage_start_ns: start,
        stage_end_ns: end,
        ..Header::new(topic, e.id, sequence, 40 + e.id, e.capture_ns)
    }
}

/// Writes a run (or another `kind`) of `episodes` to `path`; the recorder receives each message
/// 50 µs after its stage's end.
pub(crate) fn write(path: &Path, kind: Kind, episodes: &[Episode]) {
    let options = RecorderOptions {
        kind,
        foxglove: false,
        metadata: vec![("planner".into(), "reorientdiff".into())],
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(path, options).expect("create the recording");
    let mut put = |m: Message| {
        let m = Message { log_time_ns: m.publish_time_ns + 50_000, ..m };
        rec.record(m).expect("record");
    };
    for (seq, e) in episodes.iter().enumerate() {
        let seq = seq as u64;
        if let Some((start, end)) = e.stages[0] {
            // Prompt, truth, frame: in that order, ending a third, two thirds and all the way.
            let third = (end - start) / 3;
            let mut prompt = msgs::zeroed::<TaskPrompt>();
            prompt.header = header(Topic::TaskPrompt, e, seq, (start, start + third));
            put(Message::encode(&*prompt, 0));
            let mut truth = msgs::zeroed::<SceneTruth>();
            truth.header = header(Topic::SceneTruth, e, seq, (start, start + 2 * third));
            put(Message::encode(&*truth, 0));
            let mut frame = msgs::zeroed::<RgbdFrame>();
            frame.header = header(Topic::RgbdFrame, e, seq, (start, end));
            put(Message::encode(&*frame, 0));
        }
        if let Some(span) = e.stages[1] {
            let mut task = msgs::zeroed::<SceneTask>();
            task.header = header(Topic::SceneTask, e, seq, span);
            if e.no_target {
                task.target_class = -1;
                task.reason = Text::new("reason", "the prompt names no known object").expect("fits");
            }
            put(Message::encode(&*task, 0));
        }
        if let Some(span) = e.stages[2] {
            let mut grasps = msgs::zeroed::<GraspSet>();
            grasps.header = header(Topic::GraspSet, e, seq, span);
            if !e.no_target {
                grasps.pick_count = 3;
                grasps.place_count = 2;
            }
            put(Message::encode(&*grasps, 0));
        }
        if let Some(span) = e.stages[3] {
            let mut batch = msgs::zeroed::<PoseBatch>();
            batch.header = header(Topic::PoseBatch, e, seq, span);
            batch.count = if e.no_target { 0 } else { 40 };
            put(Message::encode(&*batch, 0));
        }
        if let Some(span) = e.stages[4] {
            let mut outcome = msgs::zeroed::<Outcome>();
            outcome.header = header(Topic::Outcome, e, seq, span);
            outcome.planning_ms = e.planning_ms;
            outcome.success = u8::from(e.success);
            if !e.success {
                outcome.failure = Text::new("failure", "no_plan").expect("fits");
            }
            put(Message::encode(&*outcome, 0));
        }
    }
    rec.finish().expect("finish the recording");
}
