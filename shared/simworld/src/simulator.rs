//! The world's side of the graph (the world process): the only robot-facing stage that reads
//! `scene_truth`. It builds the scene in physics, executes the robot's motion plans, renders
//! the frames it asks for, and judges and publishes the outcome on the true poses.

use episode::execute::ExecError;
use episode::{Failure, Judgement, Regime, WorldPort};
use math::pose_to_array;
use msgs::{Execution, Header, MotionPlan, Observation, Outcome, SceneTruth, Topic, request, status};
use scene::{Conditions, Scene};
use vision::{CameraModel, Intrinsics};
use world::layout::{CAMERA_FOVY_DEG, CAMERA_HEIGHT, CAMERA_WIDTH, TABLE_TOP_Z};
use world::{Catalogue, Realism};

use pipeline::PipelineError;
use pipeline::convert::{camera_fields, text_lossy};
use pipeline::robot::{Answer, Link, frame_of_observation, plan_of};

use crate::SimWorld;

/// What the world publishes in answer to a request.
pub enum Reply {
    /// On `execution`.
    Execution(Box<Execution>),
    /// On `observation`: the frame and its camera as the message's fields.
    Observation {
        /// The rendered frame.
        frame: world::RgbdFrame,
        /// fx, fy, cx, cy.
        intrinsics: [f32; 4],
        /// Camera to world: x y z qx qy qz qw.
        camera_pose: [f32; 7],
    },
    /// On `outcome`: the episode is over.
    Outcome(Box<Outcome>),
    /// Nothing to publish: the finish of an episode the run gave up (a newer episode's truth
    /// came first, so camera replay reported it interrupted); why, for the log.
    Superseded(String),
}

/// The episode the world holds.
struct Held<'a> {
    episode: u64,
    world: SimWorld<'a>,
    judgement: Option<Judgement>,
}

/// The world stage: at most one episode's scene at a time (the graph runs them in lock-step).
pub struct WorldStage<'a> {
    catalogue: &'a Catalogue,
    realism: Realism,
    held: Option<Held<'a>>,
    /// The newest episode whose truth arrived (built or not).
    newest: Option<u64>,
    /// CPU time the physics of the last finished episode took, ms.
    finished_sim_ms: f64,
}

impl<'a> WorldStage<'a> {
    /// No scene yet; each episode's world as `realism` draws it.
    pub fn new(catalogue: &'a Catalogue, realism: Realism) -> Self {
        WorldStage { catalogue, realism, held: None, newest: None, finished_sim_ms: 0.0 }
    }

    /// Builds the scene of a truth message for its episode (dropping any earlier one).
    pub fn begin(&mut self, truth: &SceneTruth) -> Result<(), PipelineError> {
        self.held = None;
        self.newest = Some(truth.header.episode);
        let scene = Scene::generate(self.catalogue, truth.scene_seed)?;
        self.begin_scene(truth.header.episode, &scene, truth.task_index as usize, truth.header.seed)
    }

    /// Builds `scene` with its task `task_index` for `episode`, whose seed is `episode_seed`
    /// (dropping any earlier one).
    pub fn begin_scene(
        &mut self,
        episode: u64,
        scene: &Scene,
        task_index: usize,
        episode_seed: u64,
    ) -> Result<(), PipelineError> {
        self.held = None;
        self.newest = Some(episode);
        let task = scene.task(task_index)?.clone();
        let conditions = Conditions::draw(self.realism, self.catalogue, scene, task_index, episode_seed)?;
        // The world answers a robot acting on its belief (the oracle plans in-process).
        let world = SimWorld::new(self.catalogue, scene, &task, conditions, Regime::Belief)?;
        self.held = Some(Held { episode, world, judgement: None });
        Ok(())
    }

    /// CPU time the physics took in the held episode so far, or else in the last finished one,
    /// ms.
    pub fn sim_ms(&self) -> f64 {
        self.held.as_ref().map_or(self.finished_sim_ms, |h| h.world.sim_ms())
    }

    /// The answer to `req`. A request the world cannot serve (no scene for its episode, a
    /// malformed plan, a camera it cannot place) is refused with the reason, never dropped: the
    /// robot then ends the episode, and its finish gets a failed outcome. An episode that a
    /// newer one's truth superseded is refused too, but its finish publishes nothing: the run
    /// already gave it up, and an outcome decided by when the new truth came would be noise.
    pub fn handle(&mut self, req: &MotionPlan) -> Reply {
        let episode = req.header.episode;
        let Some(held) = self.held.as_mut().filter(|h| h.episode == episode) else {
            let why = match self.newest {
                Some(newest) if episode < newest => {
                    format!("world: episode {episode} was superseded by episode {newest}")
                }
                _ => format!("world: no scene for episode {episode} (its scene_truth never arrived)"),
            };
            if req.request == request::FINISH {
                if self.newest.is_some_and(|newest| episode < newest) {
                    return Reply::Superseded(why);
                }
                return Reply::Outcome(refused_outcome(req, &why));
            }
            return Reply::Execution(answer(req, status::REFUSED, &why, None));
        };
        match req.request {
            request::EXECUTE => match plan_of(req) {
                Err(e) => Reply::Execution(answer(req, status::REFUSED, &format!("world: {e}"), None)),
                Ok(plan) => match held.world.execute(&plan) {
                    Ok(()) => Reply::Execution(answer(req, status::DONE, "", Some(&held.world))),
                    Err(ExecError::Failed(f)) => {
                        Reply::Execution(answer(req, status::FAILED, f.name(), Some(&held.world)))
                    }
                    Err(ExecError::World(w)) => {
                        Reply::Execution(answer(req, status::REFUSED, &format!("world: {w}"), None))
                    }
                },
            },
            request::SETTLE => match held.world.settle() {
                Ok(()) => Reply::Execution(answer(req, status::DONE, "", Some(&held.world))),
                Err(e) => Reply::Execution(answer(req, status::REFUSED, &format!("world: {e}"), None)),
            },
            request::LOOK => match camera_at(req.eye).and_then(|camera| observe(&mut held.world, &camera)) {
                Ok(reply) => reply,
                Err(why) => Reply::Execution(answer(req, status::REFUSED, &why, None)),
            },
            request::JUDGE => match held.world.judge() {
                Ok(j) => {
                    held.judgement = Some(j);
                    let mut a =
                        answer(req, status::DONE, j.failure.map_or("", Failure::name), Some(&held.world));
                    a.judged = 1;
                    a.place_success = u8::from(j.place_success);
                    a.success = u8::from(j.success);
                    a.auc = j.auc;
                    a.facing_error_deg = j.facing_error_deg;
                    a.final_pose = pose_to_array(&j.final_pose);
                    Reply::Execution(a)
                }
                Err(e) => Reply::Execution(answer(req, status::REFUSED, &format!("world: {e}"), None)),
            },
            request::FINISH => {
                let Some(held) = self.held.take() else {
                    return Reply::Outcome(refused_outcome(req, "world: no scene"));
                };
                self.finished_sim_ms = held.world.sim_ms();
                Reply::Outcome(outcome(req, held.judgement.as_ref(), held.world.grasped_other()))
            }
            other => Reply::Execution(answer(
                req,
                status::REFUSED,
                &format!("world: request {other} is none of execute 1, settle 2, look 3, judge 4, finish 5"),
                None,
            )),
        }
    }
}

/// The top-down camera at `eye`, or why the world will not place one there.
fn camera_at(eye: [f32; 3]) -> Result<CameraModel, String> {
    if !(eye.iter().all(|v| v.is_finite()) && eye[2] > TABLE_TOP_Z + 0.2 && eye[2] < 2.0) {
        return Err(format!("world: a camera at {eye:?} (it looks down from 0.2 to 2 m above the table)"));
    }
    Ok(CameraModel::looking_down(
        Intrinsics::from_fovy(CAMERA_WIDTH, CAMERA_HEIGHT, CAMERA_FOVY_DEG.to_radians()),
        math::Vector::new(eye[0], eye[1], eye[2]),
    ))
}

/// The frame from `camera`, as the reply to a look.
fn observe(world: &mut SimWorld<'_>, camera: &CameraModel) -> Result<Reply, String> {
    let frame = world.look(camera).map_err(|e| format!("world: {e}"))?;
    let (intrinsics, camera_pose) = camera_fields(&frame.camera).map_err(|e| format!("world: {e}"))?;
    Ok(Reply::Observation { frame, intrinsics, camera_pose })
}

fn answer(req: &MotionPlan, status: u32, failure: &str, world: Option<&SimWorld<'_>>) -> Box<Execution> {
    let mut a = msgs::zeroed::<Execution>();
    a.header = req.header;
    a.step = req.step;
    a.status = status;
    a.joints = world.map_or([f32::NAN; 7], |w| w.joints());
    a.final_pose = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    a.failure = text_lossy(failure);
    a
}

/// The outcome of a finished episode: the robot's account, the world's judgement (when the
/// robot placed the object) and the world's knowledge of a grasp on another object.
fn outcome(req: &MotionPlan, judgement: Option<&Judgement>, grasped_other: bool) -> Box<Outcome> {
    let mut o = msgs::zeroed::<Outcome>();
    o.header = req.header;
    o.needs_reorientation = req.needs_reorientation;
    o.reorient_success = req.reorient_success;
    o.candidates_tried = req.candidates_tried;
    o.reorientations = req.reorientations;
    o.planning_ms = req.planning_ms;
    o.auc = f32::NAN;
    o.facing_error_deg = f32::NAN;
    let robot_failure = req.failure.as_str("motion_plan.failure").unwrap_or("").to_string();
    let mut failure = robot_failure;
    if let Some(j) = judgement {
        o.place_success = u8::from(j.place_success);
        o.success = u8::from(j.success);
        o.auc = j.auc;
        o.facing_error_deg = j.facing_error_deg;
        failure = j.failure.map_or(String::new(), |f| f.name().to_string());
    }
    if grasped_other && o.success == 0 {
        failure = Failure::WrongObject.name().to_string();
    }
    o.failure = text_lossy(&failure);
    o
}

/// The outcome of an episode the world could not serve; the robot was told `_why` on the
/// step that failed, and its account names the failure it met.
fn refused_outcome(req: &MotionPlan, _why: &str) -> Box<Outcome> {
    let mut o = outcome(req, None, false);
    o.failure = text_lossy(Failure::WorldRefused.name());
    o
}

/// Writes a frame of [`Reply::Observation`] into an `observation` message answering `req`
/// (its header is the caller's).
pub fn fill_observation(
    frame: &world::RgbdFrame,
    intrinsics: [f32; 4],
    camera_pose: [f32; 7],
    req: &MotionPlan,
    out: &mut Observation,
) {
    out.step = req.step;
    out.intrinsics = intrinsics;
    out.camera_pose = camera_pose;
    out.rgb.copy_from_slice(&frame.rgb);
    out.depth.copy_from_slice(&frame.depth);
}

/// What the world answered a request with, as [`DirectLink`] keeps it.
pub enum Answered {
    /// An execution's answer.
    Execution(Box<Execution>),
    /// An observation's frame (its camera, RGB and depth: what the wire carries).
    Frame(world::RgbdFrame),
}

/// The robot's [`Link`] to a world stage in this process: each request handed to
/// [`WorldStage::handle`] where the graph would publish it, the frames stripped to what the
/// wire carries. Every request and answer is kept, in order, and the outcome of the finish.
pub struct DirectLink<'w, 'c> {
    world: &'w mut WorldStage<'c>,
    /// The requests' header: the scene task's episode, seed and capture time.
    header: Header,
    /// The requests, as sent.
    pub requests: Vec<Box<MotionPlan>>,
    /// The answers, one per request but the finish.
    pub answers: Vec<Answered>,
    /// The world's outcome, once the robot finished.
    pub outcome: Option<Box<Outcome>>,
}

impl<'w, 'c> DirectLink<'w, 'c> {
    /// `world` for the episode of `header` (the scene task's).
    pub fn new(world: &'w mut WorldStage<'c>, header: Header) -> Self {
        let header = Header::new(Topic::MotionPlan, header.episode, 0, header.seed, header.capture_ns);
        DirectLink { world, header, requests: Vec::new(), answers: Vec::new(), outcome: None }
    }

    fn request_of(&self, fill: impl FnOnce(&mut MotionPlan)) -> Box<MotionPlan> {
        let mut m = msgs::zeroed::<MotionPlan>();
        fill(&mut m);
        m.header = self.header;
        m
    }
}

impl Link for &mut DirectLink<'_, '_> {
    fn request(
        &mut self,
        fill: &mut dyn FnMut(&mut MotionPlan) -> Result<(), PipelineError>,
    ) -> Result<Answer, String> {
        let mut failed = None;
        let m = self.request_of(|m| failed = fill(m).err());
        if let Some(e) = failed {
            return Err(format!("motion plan: {e}"));
        }
        let reply = self.world.handle(&m);
        let answer = match reply {
            Reply::Execution(e) => Ok(Answered::Execution(e)),
            Reply::Observation { frame, intrinsics, camera_pose } => {
                // Through the message, as the executor reads it: the camera as its fields say.
                let mut o = msgs::zeroed::<Observation>();
                fill_observation(&frame, intrinsics, camera_pose, &m, &mut o);
                frame_of_observation(&o).map(Answered::Frame).map_err(|e| format!("observation: {e}"))
            }
            Reply::Outcome(_) | Reply::Superseded(_) => {
                Err("the world answered a request as a finish".into())
            }
        };
        self.requests.push(m);
        let answer = answer?;
        let to_robot = match &answer {
            Answered::Execution(e) => Answer::Done(e.clone()),
            Answered::Frame(f) => Answer::Frame(f.clone()),
        };
        self.answers.push(answer);
        Ok(to_robot)
    }

    fn finish(&mut self, fill: &mut dyn FnMut(&mut MotionPlan)) -> Result<(), String> {
        let m = self.request_of(|m| fill(m));
        let reply = self.world.handle(&m);
        self.requests.push(m);
        match reply {
            Reply::Outcome(o) => {
                self.outcome = Some(o);
                Ok(())
            }
            Reply::Superseded(why) => Err(why),
            _ => Err("the world did not answer the finish with an outcome".into()),
        }
    }
}
