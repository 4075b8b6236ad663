//! The robot's connection to the world it acts in: it sends plans, asks for frames and reads
//! its own joints; the world executes, renders and, at the end, judges.
//!
//! [`SimWorld`] is the world in this process: the scene in physics ([`Executor`]) and the
//! judge. The process graph puts the same world in a process of its own and carries the calls
//! over the bus. Only the oracle regime asks for [`WorldPort::truth`].

use math::Pose;
use robot::Joints;
use vision::CameraModel;
use world::{Catalogue, PlacedObject, RgbdFrame, Scene, Task, WorldError};

use crate::execute::{ExecError, Executor, REST_WAIT_STEPS};
use crate::failure::Failure;
use crate::metrics::{AUC_SUCCESS, FACING_TOLERANCE_DEG, facing_error_deg, model_points, pose_auc};
use crate::motion::Plan;

/// The simulator's state, for the oracle regime.
#[derive(Clone, Debug)]
pub struct Truth {
    /// The target's pile index (its segment in a frame).
    pub index: usize,
    /// Where the target lies now.
    pub target: Pose,
    /// Every pile object now, the target among them.
    pub pile: Vec<PlacedObject>,
}

/// How the world judged the episode once the object was placed and came to rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judgement {
    /// The target's final pose.
    pub final_pose: Pose,
    /// Inside the target compartment.
    pub place_success: bool,
    /// Nearest-neighbour AUC against the placement.
    pub auc: f32,
    /// Label facing error, degrees.
    pub facing_error_deg: f32,
    /// Placed, AUC and facing within tolerance.
    pub success: bool,
    /// Why it failed, if it did.
    pub failure: Option<Failure>,
}

/// What the robot can do to the world.
pub trait WorldPort {
    /// Executes `plan`: an outcome failure (suction missed, grasp lost) or a broken world.
    fn execute(&mut self, plan: &Plan) -> Result<(), ExecError>;
    /// Waits, the arm still, until the scene is at rest (or [`REST_WAIT_STEPS`] passed).
    fn settle(&mut self) -> Result<(), ExecError>;
    /// A frame from `camera`, of the scene as it is now.
    fn look(&mut self, camera: &CameraModel) -> Result<RgbdFrame, ExecError>;
    /// The arm's configuration, as its encoders give it.
    fn joints(&self) -> Joints;
    /// Puts the scene back as it was at the start (an oracle's privilege: no robot can).
    fn reset(&mut self) -> Result<(), ExecError>;
    /// The simulator's state: the oracle regime only.
    fn truth(&mut self) -> Result<Truth, ExecError>;
    /// Waits for rest and judges the target's pose against the task.
    fn judge(&mut self) -> Result<Judgement, ExecError>;
    /// Whether the cup ever took hold of another object than the target.
    fn grasped_other(&self) -> bool;
    /// CPU time stepping physics so far, ms.
    fn sim_ms(&self) -> f64;
}

/// The world in this process: `scene` in physics, judged on `task`.
pub struct SimWorld<'a> {
    catalogue: &'a Catalogue,
    scene: Scene,
    task: Task,
    exec: Executor,
    /// Physics time of executors reset away.
    earlier_sim_ms: f64,
    grasped_other: bool,
}

impl<'a> SimWorld<'a> {
    /// The scene as generated, the arm at home.
    pub fn new(catalogue: &'a Catalogue, scene: &Scene, task: &Task) -> Result<Self, WorldError> {
        let exec = Executor::new(catalogue, scene, task.target_index)?;
        let (scene, task) = (scene.clone(), task.clone());
        Ok(SimWorld { catalogue, scene, task, exec, earlier_sim_ms: 0.0, grasped_other: false })
    }

    /// The task it judges.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The scene with its pile as it lies now.
    fn now(&self) -> Result<Scene, WorldError> {
        Ok(Scene { objects: self.exec.pile_poses()?, ..self.scene.clone() })
    }
}

impl WorldPort for SimWorld<'_> {
    fn execute(&mut self, plan: &Plan) -> Result<(), ExecError> {
        let r = self.exec.run(plan);
        self.grasped_other |= self.exec.held_other;
        r
    }

    fn settle(&mut self) -> Result<(), ExecError> {
        self.exec.wait_for_rest(REST_WAIT_STEPS);
        Ok(())
    }

    fn look(&mut self, camera: &CameraModel) -> Result<RgbdFrame, ExecError> {
        Ok(self.now()?.renderer(self.catalogue).render(camera))
    }

    fn joints(&self) -> Joints {
        self.exec.joints()
    }

    fn reset(&mut self) -> Result<(), ExecError> {
        self.earlier_sim_ms += self.exec.sim_ms;
        self.exec = Executor::new(self.catalogue, &self.scene, self.task.target_index)?;
        Ok(())
    }

    fn truth(&mut self) -> Result<Truth, ExecError> {
        Ok(Truth {
            index: self.task.target_index,
            target: self.exec.target_pose()?,
            pile: self.exec.pile_poses()?,
        })
    }

    fn judge(&mut self) -> Result<Judgement, ExecError> {
        // Judged once it has stopped moving, not while it may still tip over.
        self.exec.wait_for_rest(REST_WAIT_STEPS);
        Ok(judge(self.catalogue, &self.task, &self.exec.target_pose()?))
    }

    fn grasped_other(&self) -> bool {
        self.grasped_other
    }

    fn sim_ms(&self) -> f64 {
        self.earlier_sim_ms + self.exec.sim_ms
    }
}

/// The target at `end` judged against `task` (docs/reference.md, section 9): inside the target
/// compartment, AUC above [`AUC_SUCCESS`] and the label within [`FACING_TOLERANCE_DEG`].
pub fn judge(catalogue: &Catalogue, task: &Task, end: &Pose) -> Judgement {
    let model = catalogue.model(task.target_class);
    let room = task.level.interior();
    let p = end.translation;
    let place_success = p.x > room.mins.x
        && p.x < room.maxs.x
        && p.y > room.mins.y
        && p.y < room.maxs.y
        && p.z > room.mins.z
        && p.z < room.maxs.z;
    let points = model_points(model, 400);
    let auc = pose_auc(model, &points, end, &task.placement);
    let facing = facing_error_deg(end, task.face.direction());
    let success = place_success && auc > AUC_SUCCESS && facing <= FACING_TOLERANCE_DEG;
    let failure = if success {
        None
    } else if place_success && facing > FACING_TOLERANCE_DEG {
        Some(Failure::WrongFacing)
    } else {
        Some(Failure::NotPlaced)
    };
    Judgement { final_pose: *end, place_success, auc, facing_error_deg: facing, success, failure }
}

/// A world that keeps a copy of every plan it is sent before passing it on: what the robot
/// did, to compare two runs.
pub struct Logged<P> {
    /// The world passed on to.
    pub world: P,
    /// The plans, in the order sent.
    pub plans: Vec<Plan>,
}

impl<P: WorldPort> Logged<P> {
    /// `world`, nothing sent yet.
    pub fn new(world: P) -> Self {
        Logged { world, plans: Vec::new() }
    }
}

impl<P: WorldPort> WorldPort for Logged<P> {
    fn execute(&mut self, plan: &Plan) -> Result<(), ExecError> {
        self.plans.push(plan.clone());
        self.world.execute(plan)
    }
    fn settle(&mut self) -> Result<(), ExecError> {
        self.world.settle()
    }
    fn look(&mut self, camera: &CameraModel) -> Result<RgbdFrame, ExecError> {
        self.world.look(camera)
    }
    fn joints(&self) -> Joints {
        self.world.joints()
    }
    fn reset(&mut self) -> Result<(), ExecError> {
        self.world.reset()
    }
    fn truth(&mut self) -> Result<Truth, ExecError> {
        self.world.truth()
    }
    fn judge(&mut self) -> Result<Judgement, ExecError> {
        self.world.judge()
    }
    fn grasped_other(&self) -> bool {
        self.world.grasped_other()
    }
    fn sim_ms(&self) -> f64 {
        self.world.sim_ms()
    }
}
