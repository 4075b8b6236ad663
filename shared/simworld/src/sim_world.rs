//! The world in one process: the scene in physics, executing the robot's plans, rendering the
//! frames it asks for, and the judge. The process graph's world process holds the same
//! [`SimWorld`] and carries the calls over the bus ([`crate::simulator`]).

use episode::execute::{ExecError, Executor, REST_WAIT_STEPS};
use episode::metrics::{AUC_SUCCESS, FACING_TOLERANCE_DEG, facing_error_deg, model_points, pose_auc};
use episode::motion::Plan;
use episode::{Failure, Judgement, Regime, Truth, WorldPort};
use math::Pose;
use robot::Joints;
use scene::{Conditions, Scene, Task};
use vision::CameraModel;
use world::{Catalogue, RgbdFrame, WorldError};

/// The world in this process: `scene` in physics as `conditions` say it really is, judged on
/// `task`, for a robot that knows what `regime` grants: in the belief regime its frames carry
/// no segmentation, and the truth and resets are refused.
pub struct SimWorld<'a> {
    catalogue: &'a Catalogue,
    scene: Scene,
    task: Task,
    conditions: Conditions,
    regime: Regime,
    exec: Executor,
    /// Physics time of executors reset away.
    earlier_sim_ms: f64,
    grasped_other: bool,
    /// Frames rendered for the robot so far (the camera's first frame is look 0).
    looks: u64,
}

impl<'a> SimWorld<'a> {
    /// The scene as the episode finds it ([`Conditions::at_rest`]), the arm at home.
    pub fn new(
        catalogue: &'a Catalogue,
        scene: &Scene,
        task: &Task,
        conditions: Conditions,
        regime: Regime,
    ) -> Result<Self, WorldError> {
        let scene = conditions.at_rest(scene);
        let exec = executor(catalogue, &scene, task, &conditions)?;
        let task = task.clone();
        Ok(SimWorld {
            catalogue,
            scene,
            task,
            conditions,
            regime,
            exec,
            earlier_sim_ms: 0.0,
            grasped_other: false,
            looks: 0,
        })
    }

    /// Refuses what only the oracle regime may ask for.
    fn oracle_only(&self, what: &'static str) -> Result<(), ExecError> {
        if self.regime == Regime::Oracle {
            Ok(())
        } else {
            Err(ExecError::World(WorldError::OracleOnly { what }))
        }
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
        self.looks += 1;
        let renderer = self.now()?.renderer(self.catalogue);
        Ok(match self.regime {
            Regime::Belief => self.conditions.observe(&renderer, camera, self.looks).without_segmentation(),
            // The oracle sees the truth: an exact frame, labelled with the camera that took it.
            Regime::Oracle => renderer.render(&self.conditions.true_camera(camera)),
        })
    }

    fn joints(&self) -> Joints {
        self.exec.joints()
    }

    fn reset(&mut self) -> Result<(), ExecError> {
        self.oracle_only("a reset")?;
        self.earlier_sim_ms += self.exec.sim_ms;
        self.exec = executor(self.catalogue, &self.scene, &self.task, &self.conditions)?;
        Ok(())
    }

    fn truth(&mut self) -> Result<Truth, ExecError> {
        self.oracle_only("the truth")?;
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

/// The scene in physics as `conditions` have it, the arm at home.
fn executor(
    catalogue: &Catalogue,
    scene: &Scene,
    task: &Task,
    conditions: &Conditions,
) -> Result<Executor, WorldError> {
    Executor::new(catalogue, &scene.objects, &scene.shelf_objects, task.target_index, &conditions.physics)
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
