//! The robot's connection to the world it acts in: it sends plans, asks for frames and reads
//! its own joints; the world executes, renders and, at the end, judges.
//!
//! The world behind it is the world side's (`simworld::SimWorld` in one process, the world
//! process over the bus); this crate holds only the interface. Only the oracle regime asks for
//! [`WorldPort::truth`].

use math::Pose;
use robot::Joints;
use vision::CameraModel;
use world::{PlacedObject, RgbdFrame};

use crate::execute::ExecError;
use crate::failure::Failure;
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
    /// Waits, the arm still, until the scene is at rest (or [`crate::execute::REST_WAIT_STEPS`] passed).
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
