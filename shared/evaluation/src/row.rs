//! One finished episode: a line of `episodes.jsonl`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::jobs::{Job, key};

/// A pose in a row: position (m) and quaternion (x, y, z, w).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseRow {
    pub position: [f64; 3],
    pub quaternion: [f64; 4],
}

impl PoseRow {
    pub fn of(pose: &math::Pose) -> Self {
        let [x, y, z, w] = math::quat_to_xyzw(pose.rotation);
        let t = pose.translation.to_array();
        PoseRow { position: t.map(f64::from), quaternion: [x, y, z, w].map(f64::from) }
    }
}

/// An episode's outcome with the job that ran it. The fields are in alphabetical order, the
/// order of the lines written before this type, so a resumed file reads as one. Times are
/// wall clock, ms; counts and outcomes are deterministic from the job.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Nearest-neighbour AUC of the final pose against the target.
    pub adds_auc: Option<f64>,
    pub candidates_tried: usize,
    pub episode_seed: u64,
    /// The commanded facing.
    pub face: String,
    pub facing_error_deg: Option<f64>,
    /// Why it failed (`episode::Failure`'s name).
    pub failure: Option<String>,
    pub final_pose: Option<PoseRow>,
    /// Drops the foresight simulated, and their time (none in a row written before they were
    /// kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foresight_drops: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foresight_ms: Option<f64>,
    pub grasps_ms: Option<f64>,
    pub ik_calls: usize,
    pub ik_ms: f64,
    /// `planner/scene seed/task index/episode seed`.
    pub key: String,
    pub motion_planning_ms: f64,
    pub needs_reorientation: bool,
    pub perception_ms: Option<f64>,
    pub place_success: bool,
    pub placement: PoseRow,
    pub planner: String,
    pub planner_note: Option<String>,
    /// Observation to the first executable plan (none: no plan).
    pub planning_ms: Option<f64>,
    /// The sentence the task was asked in.
    pub prompt: String,
    pub regime: String,
    pub reorient_success: bool,
    pub reorientation_pose: Option<PoseRow>,
    pub reorientations: usize,
    /// From each settle that left no regrasp to the next plan, summed (none: one
    /// reorientation at most).
    pub replanning_ms: Option<f64>,
    pub rrt_calls: usize,
    pub rrt_ms: f64,
    pub sampling_ms: Option<f64>,
    /// The scene seed.
    pub seed: u64,
    pub settled_pose: Option<PoseRow>,
    pub sim_ms: f64,
    pub success: bool,
    /// The target's YCB id.
    pub target_class: String,
    pub task_index: usize,
    pub total_ms: f64,
    /// The world it ran in: `realistic` or `ideal`.
    pub world: String,
}

impl EpisodeRow {
    /// The row of `job`'s outcome `o`, run on `task` in `regime` and world `realism`.
    pub fn of(
        job: &Job,
        o: &episode::Outcome,
        task: &scene::Task,
        (regime, realism): (episode::Regime, world::Realism),
    ) -> Self {
        let (planner, setting, k) = job;
        let pose = |p: &Option<math::Pose>| p.as_ref().map(PoseRow::of);
        EpisodeRow {
            adds_auc: o.auc.map(f64::from),
            candidates_tried: o.candidates_tried,
            episode_seed: o.episode_seed,
            face: task.face.name().to_string(),
            facing_error_deg: o.facing_error_deg.map(f64::from),
            failure: o.failure.map(|f| f.name().to_string()),
            final_pose: pose(&o.final_pose),
            foresight_drops: Some(o.times.foresight_drops),
            foresight_ms: Some(o.times.foresight_ms),
            grasps_ms: o.stages.map(|s| s.grasps_ms),
            ik_calls: o.times.ik_calls,
            ik_ms: o.times.ik_ms,
            key: key(planner, *setting, *k),
            motion_planning_ms: o.times.ik_ms + o.times.rrt_ms,
            needs_reorientation: o.needs_reorientation,
            perception_ms: o.stages.map(|s| s.perception_ms),
            place_success: o.place_success,
            placement: PoseRow::of(&o.placement),
            planner: planner.clone(),
            planner_note: o.planner_note.clone(),
            planning_ms: o.planning_ms,
            prompt: task.prompt.clone(),
            regime: regime.name().to_string(),
            reorient_success: o.reorient_success,
            reorientation_pose: pose(&o.reorientation_pose),
            reorientations: o.reorientations,
            replanning_ms: o.replanning_ms,
            rrt_calls: o.times.rrt_calls,
            rrt_ms: o.times.rrt_ms,
            sampling_ms: o.stages.map(|s| s.sampling_ms),
            seed: o.seed,
            settled_pose: pose(&o.settled_pose),
            sim_ms: o.sim_ms,
            success: o.success,
            target_class: task.target_class.ycb_id().to_string(),
            task_index: o.task_index,
            total_ms: o.total_ms,
            world: realism.name().to_string(),
        }
    }

    /// Solved with one reorientation at most: the paper's single reorientation.
    pub fn single_reorientation(&self) -> bool {
        self.replanning_ms.is_none()
    }
}

/// A row of a log with the line it was read from (a merge copies lines as they are: a row
/// written again could differ in a float's last digit).
#[derive(Clone, Debug)]
pub struct LoggedRow {
    pub row: EpisodeRow,
    pub line: String,
}

/// The rows of an earlier run's `episodes.jsonl` (none if there is no file). A line cut off by
/// an interrupted run, or not a row, is dropped with a note on standard error, and its episode
/// redone, not trusted.
pub fn read_log(path: &Path) -> Vec<LoggedRow> {
    let mut rows = Vec::new();
    if let Ok(text) = std::fs::read_to_string(path) {
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<EpisodeRow>(line) {
                Ok(row) => rows.push(LoggedRow { row, line: line.to_string() }),
                Err(_) => eprintln!("{}:{}: incomplete line, episode will be rerun", path.display(), i + 1),
            }
        }
    }
    rows
}
