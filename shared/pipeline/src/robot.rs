//! The robot's side of the graph (the executor process): its belief from the wire messages it
//! subscribes to, never `scene_truth`, and the world it acts in reached over the bus, as a
//! [`WorldPort`]: requests go out on `motion_plan`, answers come back on `execution` and
//! `observation`.

use episode::belief::obstacles_around;
use episode::execute::ExecError;
use episode::motion::{Plan, Segment};
use episode::port::{Judgement, Truth};
use std::time::Instant;

use episode::{Belief, Failure, GivenPlanner, Regime, Robot, StageTimes, WorldPort};
use msgs::{
    Execution, GraspSet, Header, MotionPlan, PoseBatch, RgbdFrame, SceneTask, TaskPrompt, request, segment,
    status,
};
use planner::Kind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot::{Joints, panda};
use vision::CameraModel;
use world::Catalogue;

use crate::PipelineError;
use crate::clock::{ms_between, now_ns};
use crate::convert::{camera_of, class_of, pose_of, shelf_of};
use crate::stages::{Stream, stage_seed};

/// The robot's belief from one episode's messages: perception's target, estimated pose,
/// placement and mask (`scene_task`), the grasps (`grasp_set`), the frame's depth for the
/// obstacles, and the prompt's sentence and shelf map. `Ok(Err(reason))` when perception gave
/// nothing to plan with.
pub fn belief_of_messages(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    prompt: &TaskPrompt,
    task: &SceneTask,
    grasps: &GraspSet,
) -> Result<Result<Belief, String>, PipelineError> {
    if task.target_class < 0 {
        let reason = task.reason.as_str("scene_task.reason").unwrap_or("?");
        return Ok(Err(format!("no target: {reason}")));
    }
    if task.has_placement == 0 {
        return Ok(Err("no placement on the shelf map".into()));
    }
    if grasps.picks().is_empty() || grasps.places().is_empty() {
        return Ok(Err("no grasps".into()));
    }
    let class = class_of(task.target_class, "scene_task.target_class")?;
    let object = pose_of(&task.object_pose, "scene_task.object_pose")?;
    let placement = pose_of(&task.placement, "scene_task.placement")?;
    let shelf = shelf_of(prompt)?;
    let sentence = prompt.prompt.as_str("task_prompt.prompt")?.to_string();
    let seen = world_frame(camera_of(frame)?, &frame.rgb, &frame.depth);
    let mask: Vec<bool> = task.mask.iter().map(|&m| m != 0).collect();
    let model = catalogue.model(class);
    let grasps_of = |a: &[[f32; 6]]| a.iter().map(|g| grasp::Grasp::from_array(*g)).collect::<Vec<_>>();
    Ok(Ok(Belief {
        prompt: sentence,
        class,
        object,
        picks: grasps_of(grasps.picks()),
        places: grasps_of(grasps.places()),
        placement,
        obstacles: obstacles_around(catalogue, &seen, &shelf, model, &object, &mask),
        shelf,
    }))
}

/// The frame an `observation` carries, as the robot takes it.
pub fn frame_of_observation(o: &msgs::Observation) -> Result<world::RgbdFrame, PipelineError> {
    Ok(world_frame(crate::convert::camera_of_observation(o)?, &o.rgb, &o.depth))
}

/// A frame as the library takes it; the segmentation, ground truth, is not on the wire.
pub fn world_frame(camera: CameraModel, rgb: &[u8], depth: &[f32]) -> world::RgbdFrame {
    world::RgbdFrame { camera, rgb: rgb.to_vec(), depth: depth.to_vec(), segmentation: vec![0; depth.len()] }
}

/// Writes `plan` into a motion plan's segments and waypoints.
pub fn fill_plan(plan: &Plan, out: &mut MotionPlan) -> Result<(), PipelineError> {
    let mut segments = Vec::new();
    let mut waypoints: Vec<[f32; 7]> = Vec::new();
    for s in &plan.segments {
        match s {
            Segment::Path(path) => {
                segments.push([segment::PATH, waypoints.len() as u32, path.len() as u32]);
                waypoints.extend(path.iter());
            }
            Segment::Attach => segments.push([segment::SUCTION_ON, 0, 0]),
            Segment::Release => segments.push([segment::SUCTION_OFF, 0, 0]),
        }
    }
    out.segment_count = msgs::fill("motion_plan.segments", &mut out.segments, &segments)?;
    out.waypoint_count = msgs::fill("motion_plan.waypoints", &mut out.waypoints, &waypoints)?;
    Ok(())
}

/// The plan a motion plan carries, checked: segment kinds, waypoint ranges within the
/// waypoints sent, every joint finite and within the Panda's limits.
pub fn plan_of(msg: &MotionPlan) -> Result<Plan, PipelineError> {
    let bad = |field: &'static str, problem: String| PipelineError::Field { field, problem };
    if msg.segment_count as usize > msgs::MAX_SEGMENTS {
        return Err(bad(
            "motion_plan.segment_count",
            format!("{} segments, at most {} fit", msg.segment_count, msgs::MAX_SEGMENTS),
        ));
    }
    if msg.waypoint_count as usize > msgs::MAX_WAYPOINTS {
        return Err(bad(
            "motion_plan.waypoint_count",
            format!("{} waypoints, at most {} fit", msg.waypoint_count, msgs::MAX_WAYPOINTS),
        ));
    }
    let waypoints = msg.waypoints();
    for (i, q) in waypoints.iter().enumerate() {
        for (j, &v) in q.iter().enumerate() {
            let (lo, hi) = (panda::LIMITS.min[j], panda::LIMITS.max[j]);
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(
                    "motion_plan.waypoints",
                    format!("waypoint {i}, joint {}: {v} rad is outside the limits [{lo}, {hi}]", j + 1),
                ));
            }
        }
    }
    let mut segments = Vec::new();
    let mut end: Option<Joints> = None;
    for (k, &[kind, first, count]) in msg.segments().iter().enumerate() {
        segments.push(match kind {
            segment::PATH => {
                let (first, count) = (first as usize, count as usize);
                let path = waypoints.get(first..first.saturating_add(count)).ok_or_else(|| {
                    bad(
                        "motion_plan.segments",
                        format!(
                            "segment {k}: waypoints {first}..{} of {} sent",
                            first + count,
                            waypoints.len()
                        ),
                    )
                })?;
                end = path.last().copied().or(end);
                Segment::Path(path.to_vec())
            }
            segment::SUCTION_ON => Segment::Attach,
            segment::SUCTION_OFF => Segment::Release,
            other => {
                return Err(bad(
                    "motion_plan.segments",
                    format!("segment {k}: kind {other} is none of path 1, suction on 2, suction off 3"),
                ));
            }
        });
    }
    Ok(Plan { segments, end: end.unwrap_or(panda::HOME), rough: Vec::new() })
}

/// What the world answered.
pub enum Answer {
    /// An `execution` message.
    Done(Box<Execution>),
    /// An `observation`, as a library frame.
    Frame(world::RgbdFrame),
}

/// The robot's end of the bus: sends one request and waits for its answer (the process
/// implements it over iceoryx2; tests, directly).
pub trait Link {
    /// Publishes a `motion_plan` that `fill` writes (step and request set), and returns the
    /// world's answer to it, or why there is none (a timeout, a shutdown).
    fn request(
        &mut self,
        fill: &mut dyn FnMut(&mut MotionPlan) -> Result<(), PipelineError>,
    ) -> Result<Answer, String>;

    /// Publishes the episode's last `motion_plan`, which `fill` writes; the world answers it
    /// with the outcome, not to the robot.
    fn finish(&mut self, fill: &mut dyn FnMut(&mut MotionPlan)) -> Result<(), String>;
}

/// The world over the bus, as the robot's [`WorldPort`]. What it cannot serve (a reset, the
/// truth: an oracle's) or a refused request is a [`Failure::WorldRefused`]; the reason is kept
/// in [`RemoteWorld::refused`].
pub struct RemoteWorld<L> {
    link: L,
    step: u32,
    joints: Joints,
    /// Why the world last refused, if it did.
    pub refused: Option<String>,
}

impl<L: Link> RemoteWorld<L> {
    /// The world behind `link`, the arm at home.
    pub fn new(link: L) -> Self {
        RemoteWorld { link, step: 0, joints: panda::HOME, refused: None }
    }

    /// Requests sent so far.
    pub fn steps(&self) -> u32 {
        self.step
    }

    /// Sends the robot's account of the episode as its last request.
    pub fn finish(
        &mut self,
        out: &episode::Outcome,
        planning_ms: f64,
        note: Option<&str>,
    ) -> Result<(), String> {
        let step = self.step;
        self.step += 1;
        self.link.finish(&mut |m| {
            m.step = step;
            m.request = request::FINISH;
            fill_finish(out, planning_ms, note, m);
        })
    }

    fn ask(
        &mut self,
        kind: u32,
        fill: &mut dyn FnMut(&mut MotionPlan) -> Result<(), PipelineError>,
    ) -> Result<Answer, ExecError> {
        let step = self.step;
        self.step += 1;
        let answer = self.link.request(&mut |m: &mut MotionPlan| {
            m.step = step;
            m.request = kind;
            fill(m)
        });
        answer.map_err(|e| self.refuse(e))
    }

    fn refuse(&mut self, why: String) -> ExecError {
        self.refused = Some(why);
        ExecError::Failed(Failure::WorldRefused)
    }

    /// An `execution` answer as a result; the joints it reports become the arm's.
    fn done(&mut self, answer: Answer) -> Result<Box<Execution>, ExecError> {
        let Answer::Done(e) = answer else {
            return Err(self.refuse("a frame where a status was due".into()));
        };
        let failure = e.failure.as_str("execution.failure").unwrap_or("?").to_string();
        match e.status {
            status::DONE | status::FAILED if e.joints.iter().all(|v| v.is_finite()) => self.joints = e.joints,
            status::DONE | status::FAILED => return Err(self.refuse(format!("joints {:?}", e.joints))),
            _ => return Err(self.refuse(failure)),
        }
        if e.status == status::FAILED {
            return Err(ExecError::Failed(Failure::by_name(&failure).unwrap_or(Failure::WorldRefused)));
        }
        Ok(e)
    }
}

impl<L: Link> WorldPort for RemoteWorld<L> {
    fn execute(&mut self, plan: &Plan) -> Result<(), ExecError> {
        let answer = self.ask(request::EXECUTE, &mut |m| fill_plan(plan, m))?;
        self.done(answer).map(|_| ())
    }

    fn settle(&mut self) -> Result<(), ExecError> {
        let answer = self.ask(request::SETTLE, &mut |_| Ok(()))?;
        self.done(answer).map(|_| ())
    }

    fn look(&mut self, camera: &CameraModel) -> Result<world::RgbdFrame, ExecError> {
        let eye = camera.camera_to_world.translation;
        match self.ask(request::LOOK, &mut |m| {
            m.eye = [eye.x, eye.y, eye.z];
            Ok(())
        })? {
            Answer::Frame(f) => Ok(f),
            Answer::Done(e) => {
                Err(self.refuse(e.failure.as_str("execution.failure").unwrap_or("no frame").to_string()))
            }
        }
    }

    fn joints(&self) -> Joints {
        self.joints
    }

    fn reset(&mut self) -> Result<(), ExecError> {
        Err(self.refuse("a reset of the world is an oracle's: not served over the graph".into()))
    }

    fn truth(&mut self) -> Result<Truth, ExecError> {
        Err(self.refuse("the truth is an oracle's: not served over the graph".into()))
    }

    fn judge(&mut self) -> Result<Judgement, ExecError> {
        let answer = self.ask(request::JUDGE, &mut |_| Ok(()))?;
        let e = self.done(answer)?;
        let final_pose =
            pose_of(&e.final_pose, "execution.final_pose").map_err(|err| self.refuse(err.to_string()))?;
        let failure = e.failure.as_str("execution.failure").ok().and_then(Failure::by_name);
        Ok(Judgement {
            final_pose,
            place_success: e.place_success != 0,
            auc: e.auc,
            facing_error_deg: e.facing_error_deg,
            success: e.success != 0,
            failure,
        })
    }

    fn grasped_other(&self) -> bool {
        // The world knows; the robot does not.
        false
    }

    fn sim_ms(&self) -> f64 {
        0.0
    }
}

/// The robot's account of an episode, written into its last request ([`request::FINISH`]).
pub fn fill_finish(out: &episode::Outcome, planning_ms: f64, note: Option<&str>, m: &mut MotionPlan) {
    m.needs_reorientation = u8::from(out.needs_reorientation);
    m.reorient_success = u8::from(out.reorient_success);
    m.candidates_tried = out.candidates_tried as u32;
    m.reorientations = out.reorientations as u32;
    m.planning_ms = planning_ms;
    m.failure = crate::convert::text_lossy(out.failure.map_or("", |f| f.name()));
    m.note = crate::convert::text_lossy(note.unwrap_or(""));
}

/// One episode's messages.
pub struct Inputs<'a> {
    pub frame: &'a RgbdFrame,
    pub prompt: &'a TaskPrompt,
    pub task: &'a SceneTask,
    pub grasps: &'a GraspSet,
    pub batch: &'a PoseBatch,
}

/// The robot's episode: its belief from `inputs`, the batch's poses tried in order, plans
/// executed by the world behind `link`, and its account as the last request, which it also
/// returns (the world's outcome adds what only the world knows). `Err` when the episode could
/// not be carried to its end (the link broke, a message is malformed).
pub fn act<L: Link>(
    catalogue: &Catalogue,
    kind: Kind,
    inputs: &Inputs<'_>,
    link: L,
) -> Result<episode::Outcome, String> {
    let start_ns = now_ns();
    let clock = Instant::now();
    let header = inputs.task.header;
    let placement = pose_of(&inputs.task.placement, "scene_task.placement").unwrap_or(math::Pose::IDENTITY);
    let mut out = episode::Outcome::blank(kind.name(), 0, 0, header.seed, placement);
    let mut port = RemoteWorld::new(link);
    let belief = belief_of_messages(catalogue, inputs.frame, inputs.prompt, inputs.task, inputs.grasps);
    let (result, note, planning) = match belief {
        Err(e) => (Err(episode::Failure::NotPerceived), Some(e.to_string()), None),
        Ok(Err(reason)) => (Err(episode::Failure::NotPerceived), Some(reason), None),
        Ok(Ok(belief)) => {
            let frame = camera_of(inputs.frame)
                .map(|camera| world_frame(camera, &inputs.frame.rgb, &inputs.frame.depth))
                .map_err(|e| e.to_string())?;
            let poses = inputs
                .batch
                .poses()
                .iter()
                .map(|p| pose_of(p, "pose_batch.poses"))
                .collect::<Result<Vec<_>, PipelineError>>()
                .map_err(|e| e.to_string())?;
            let stage = |h: &Header| ms_between(h.stage_start_ns, h.stage_end_ns);
            let mut planner = GivenPlanner {
                name: kind.name(),
                poses,
                budget: msgs::MAX_POSES,
                stages: Some(StageTimes {
                    perception_ms: stage(&inputs.task.header),
                    grasps_ms: stage(&inputs.grasps.header),
                    sampling_ms: stage(&inputs.batch.header),
                }),
                note: None,
                prefilter: kind.prefilter(),
            };
            let seed = stage_seed(header.seed, Stream::Executor);
            let mut estimator = pose::Estimator::new().seed(seed);
            let mut robot = Robot::new(
                catalogue,
                belief,
                ChaCha8Rng::seed_from_u64(seed),
                Regime::Belief,
                Some(&mut estimator),
            );
            robot.started_at(clock);
            let r = robot.run(&mut planner, &frame, None, &mut port, &mut out).map_err(|e| e.to_string())?;
            out.times = robot.planning_times();
            (r, robot.note().or_else(|| port.refused.clone()), robot.planning_ms())
        }
    };
    if result.is_err() {
        out.needs_reorientation |= planning.is_none();
    }
    out.failure = result.err();
    let planning_ms = planning.map_or(f64::NAN, |ms| ms_between(header.capture_ns, start_ns) + ms);
    port.finish(&out, planning_ms, note.as_deref())?;
    out.planning_ms = planning_ms.is_finite().then_some(planning_ms);
    out.planner_note = note;
    out.total_ms = clock.elapsed().as_secs_f64() * 1e3 + ms_between(header.capture_ns, start_ns);
    Ok(out)
}
