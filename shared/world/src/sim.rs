//! The physics simulation: a thin, deterministic handle over rapier.
//!
//! Gravity is -z (rapier's default is -y), the step is 1/240 s as in ReorientBot's PyBullet
//! setup, friction 0.7. Bodies are identified by [`BodyId`]; an object body carries one collider
//! per convex part with the density that gives the catalogue mass. Suction is a fixed joint
//! between a kinematic holder and the object ([`Simulation::attach`]).
//!
//! Determinism: rapier is bitwise deterministic on one machine for the same insertion order and
//! step sequence, and nothing here iterates an unordered container.

use math::{Pose, Vector};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::SharedShape;
use rapier3d::prelude::{
    ColliderBuilder, FixedJointBuilder, ImpulseJointHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};

use crate::WorldError;
use crate::catalogue::ObjectModel;
use crate::layout::StaticPart;

/// Simulation time step, s.
pub const DT: f32 = 1.0 / 240.0;
/// Friction coefficient of every contact (ReorientBot uses 0.7).
pub const FRICTION: f32 = 0.7;

/// Linear velocity damping, 1/s (PyBullet's default is 0.04).
pub const LINEAR_DAMPING: f32 = 0.04;
/// Angular velocity damping, 1/s. Higher than PyBullet's 0.04: rapier has no rolling friction,
/// and without it a can or bottle on its side keeps rocking and rolling for many seconds.
pub const ANGULAR_DAMPING: f32 = 0.3;

/// Objects may sleep when no point of them moves faster than this, m/s, for 0.5 s. Rapier's
/// default (0.05) lets a leaning object creep to sleep mid-slide; 1 cm/s keeps it simulated
/// until it has really stopped.
pub const SLEEP_SPEED: f32 = 0.01;

/// The contacts' physics of a whole world. The robot foresees with [`Physics::NOMINAL`]; the
/// realistic world draws its own, which the robot does not know.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// Friction coefficient of every contact.
    pub friction: f32,
    /// Restitution of every contact (0: no bounce).
    pub restitution: f32,
}

impl Physics {
    /// The catalogue's physics: [`FRICTION`], no bounce.
    pub const NOMINAL: Physics = Physics { friction: FRICTION, restitution: 0.0 };
}

/// One object's physics relative to its catalogue model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPhysics {
    /// Its mass over the catalogue's.
    pub mass_scale: f32,
    /// Its centre of mass's offset from the uniform-density one, object frame, m.
    pub com_offset: Vector,
}

impl BodyPhysics {
    /// The catalogue's mass, uniform density.
    pub const NOMINAL: BodyPhysics = BodyPhysics { mass_scale: 1.0, com_offset: Vector::ZERO };
}

/// A scene's physics: its contacts' and each object's, pile and shelf, in scene order. Objects
/// beyond the lists have the catalogue's.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenePhysics {
    /// Every contact.
    pub contacts: Physics,
    /// Pile object `i`'s.
    pub pile: Vec<BodyPhysics>,
    /// Shelf object `j`'s.
    pub shelf: Vec<BodyPhysics>,
}

impl ScenePhysics {
    /// The catalogue's physics throughout.
    pub fn nominal() -> Self {
        ScenePhysics { contacts: Physics::NOMINAL, pile: Vec::new(), shelf: Vec::new() }
    }

    /// Pile object `i`'s physics.
    pub fn pile(&self, i: usize) -> &BodyPhysics {
        self.pile.get(i).unwrap_or(&BodyPhysics::NOMINAL)
    }

    /// Shelf object `j`'s physics.
    pub fn shelf(&self, j: usize) -> &BodyPhysics {
        self.shelf.get(j).unwrap_or(&BodyPhysics::NOMINAL)
    }
}

/// A body in a [`Simulation`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BodyId(RigidBodyHandle);

/// A suction attachment in a [`Simulation`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AttachmentId(ImpulseJointHandle);

/// How a call to [`Simulation::step_until_asleep`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SettleReport {
    /// Steps taken.
    pub steps: usize,
    /// Whether every dynamic body was asleep at the end (false: the step cap was hit).
    pub asleep: bool,
}

/// A rigid-body world with z up.
pub struct Simulation {
    world: PhysicsWorld,
    steps: u64,
    sleep_speed: f32,
    physics: Physics,
}

impl Default for Simulation {
    fn default() -> Self {
        Self::new()
    }
}

impl Simulation {
    /// An empty world with the nominal physics: gravity 9.81 m/s^2 along -z, step [`DT`].
    pub fn new() -> Self {
        Self::with_physics(Physics::NOMINAL)
    }

    /// An empty world whose contacts have `physics`.
    pub fn with_physics(physics: Physics) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = DT;
        Self { world, steps: 0, sleep_speed: SLEEP_SPEED, physics }
    }

    /// A collider of `shape` with this world's contact physics.
    fn collider(&self, shape: SharedShape) -> ColliderBuilder {
        ColliderBuilder::new(shape).friction(self.physics.friction).restitution(self.physics.restitution)
    }

    /// Adds fixed environment parts (floor, table, shelf).
    pub fn add_static(&mut self, parts: &[StaticPart]) {
        for p in parts {
            let collider = self.collider(p.shape.clone()).position(p.pose);
            self.world.insert_collider(collider, None);
        }
    }

    /// Adds a dynamic object at `pose`. Continuous collision detection is on: a dropped object
    /// moves ~1.3 cm per step at 3 m/s, more than a bin wall is thick.
    pub fn add_object(&mut self, model: &ObjectModel, pose: Pose) -> Result<BodyId, WorldError> {
        self.add_object_with(model, pose, &BodyPhysics::NOMINAL)
    }

    /// Adds a dynamic object at `pose` whose mass and centre of mass are `body`'s. Its inertia
    /// is the uniform-density one scaled with the mass, about the shifted centre.
    pub fn add_object_with(
        &mut self,
        model: &ObjectModel,
        pose: Pose,
        body_physics: &BodyPhysics,
    ) -> Result<BodyId, WorldError> {
        if !pose.is_finite() {
            return Err(WorldError::NonFinitePose { what: model.class.to_string() });
        }
        let density = model.density();
        let nominal = *body_physics == BodyPhysics::NOMINAL;
        let mut builder = RigidBodyBuilder::dynamic()
            .pose(pose)
            .ccd_enabled(true)
            .linear_damping(LINEAR_DAMPING)
            .angular_damping(ANGULAR_DAMPING);
        if !nominal {
            let mut mass = model
                .parts
                .iter()
                .map(|part| part.shape.mass_properties(density).transform_by(&part.pose))
                .fold(MassProperties::default(), |a, b| a + b);
            mass.set_mass(mass.mass() * body_physics.mass_scale, true);
            mass.local_com += body_physics.com_offset;
            builder = builder.additional_mass_properties(mass);
        }
        let body = self.world.insert_body(builder);
        if let Some(b) = self.world.bodies.get_mut(body) {
            b.activation_mut().normalized_linear_threshold = self.sleep_speed;
        }
        for part in &model.parts {
            // Drawn mass lives on the body; the colliders then only touch.
            let collider = self.collider(part.shape.clone()).position(part.pose).density(if nominal {
                density
            } else {
                0.0
            });
            self.world.insert_collider(collider, Some(body));
        }
        Ok(BodyId(body))
    }

    /// Adds a kinematic (position-driven) body made of `shapes` (each with its pose in the body
    /// frame); it pushes dynamic bodies but nothing pushes it.
    pub fn add_kinematic(&mut self, shapes: &[(Pose, SharedShape)], pose: Pose) -> BodyId {
        let body = self.world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(pose));
        for (local, shape) in shapes {
            let collider = self.collider(shape.clone()).position(*local);
            self.world.insert_collider(collider, Some(body));
        }
        BodyId(body)
    }

    /// Sets where a kinematic body will be after the next step (it moves there with the velocity
    /// that takes, pushing what it meets).
    pub fn set_kinematic_target(&mut self, id: BodyId, pose: Pose) -> Result<(), WorldError> {
        let body = self.world.bodies.get_mut(id.0).ok_or(WorldError::NoSuchBody(id))?;
        body.set_next_kinematic_position(pose);
        Ok(())
    }

    /// Removes a body with its colliders and joints.
    pub fn remove(&mut self, id: BodyId) -> Result<(), WorldError> {
        self.world.remove_body(id.0).map(|_| ()).ok_or(WorldError::NoSuchBody(id))
    }

    /// Suction: holds `object` rigidly to `holder` at their current relative pose.
    pub fn attach(&mut self, holder: BodyId, object: BodyId) -> Result<AttachmentId, WorldError> {
        let holder_pose = self.pose(holder)?;
        let object_pose = self.pose(object)?;
        // Held, the object and the cup move as one: contacts between them would only fight the
        // joint.
        let joint = FixedJointBuilder::new()
            .local_frame1(holder_pose.inv_mul(&object_pose))
            .local_frame2(Pose::IDENTITY)
            .contacts_enabled(false);
        let handle = self.world.insert_impulse_joint(holder.0, object.0, joint);
        self.world.wake_up(object.0, true);
        Ok(AttachmentId(handle))
    }

    /// Releases a suction attachment; the object falls under gravity from the next step.
    pub fn detach(&mut self, attachment: AttachmentId) {
        let object = self.world.impulse_joints().find(|(h, _)| *h == attachment.0).map(|(_, j)| j.body2());
        if let Some(object) = object {
            self.world.remove_impulse_joint(attachment.0);
            self.world.wake_up(object, true);
        }
    }

    /// Advances one step of [`DT`].
    pub fn step(&mut self) {
        self.world.step();
        self.steps += 1;
    }

    /// Steps until every dynamic body sleeps (point speeds below [`SLEEP_SPEED`] for 0.5 s) or
    /// `max_steps` have been taken.
    pub fn step_until_asleep(&mut self, max_steps: usize) -> SettleReport {
        for steps in 0..max_steps {
            if self.all_asleep() {
                return SettleReport { steps, asleep: true };
            }
            self.step();
        }
        SettleReport { steps: max_steps, asleep: self.all_asleep() }
    }

    /// Whether every dynamic body is asleep.
    pub fn all_asleep(&self) -> bool {
        self.world.bodies.iter().all(|(_, b)| !b.is_dynamic() || b.is_sleeping())
    }

    /// Whether this body is asleep (kinematic and fixed bodies count as asleep).
    pub fn is_asleep(&self, id: BodyId) -> Result<bool, WorldError> {
        let b = self.world.bodies.get(id.0).ok_or(WorldError::NoSuchBody(id))?;
        Ok(!b.is_dynamic() || b.is_sleeping())
    }

    /// Every dynamic body that is not asleep.
    pub fn awake_bodies(&self) -> Vec<BodyId> {
        self.world
            .bodies
            .iter()
            .filter(|(_, b)| b.is_dynamic() && !b.is_sleeping())
            .map(|(h, _)| BodyId(h))
            .collect()
    }

    /// Current pose of a body.
    pub fn pose(&self, id: BodyId) -> Result<Pose, WorldError> {
        self.world.bodies.get(id.0).map(|b| *b.position()).ok_or(WorldError::NoSuchBody(id))
    }

    /// Mass of a body, kg.
    pub fn mass(&self, id: BodyId) -> Result<f32, WorldError> {
        self.world.bodies.get(id.0).map(|b| b.mass()).ok_or(WorldError::NoSuchBody(id))
    }

    /// Linear speed of a body, m/s.
    pub fn speed(&self, id: BodyId) -> Result<f32, WorldError> {
        self.world.bodies.get(id.0).map(|b| b.linvel().length()).ok_or(WorldError::NoSuchBody(id))
    }

    /// Steps taken since creation.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time since creation, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * DT as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalogue::{Catalogue, ObjectClass};
    use crate::layout::{TABLE_TOP_Z, table_and_floor};

    fn drop_box(sim: &mut Simulation, cat: &Catalogue, z: f32) -> BodyId {
        sim.add_static(&table_and_floor());
        let pose = Pose::from_translation(Vector::new(0.5, 0.0, z));
        sim.add_object(cat.model(ObjectClass::CrackerBox), pose).unwrap()
    }

    #[test]
    fn a_dropped_box_comes_to_rest_on_the_table() {
        let cat = Catalogue::builtin();
        let mut sim = Simulation::new();
        let id = drop_box(&mut sim, &cat, TABLE_TOP_Z + 0.105 + 0.01);
        let report = sim.step_until_asleep(2000);
        assert!(report.asleep, "{report:?}");
        // Resting upright: centre at table top + half height (0.105), within 3 mm.
        let z = sim.pose(id).unwrap().translation.z;
        assert!((z - (TABLE_TOP_Z + 0.105)).abs() < 0.003, "z = {z}");
    }

    #[test]
    fn same_inputs_give_bitwise_identical_poses() {
        let cat = Catalogue::builtin();
        let run = || {
            let mut sim = Simulation::new();
            drop_box(&mut sim, &cat, 0.3);
            let tilted = Pose::from_parts(Vector::new(0.52, 0.01, 0.5), math::Rotation::from_rotation_x(0.7));
            let b = sim.add_object(cat.model(ObjectClass::MustardBottle), tilted).unwrap();
            for _ in 0..300 {
                sim.step();
            }
            let p = sim.pose(b).unwrap();
            (p.translation.to_array(), p.rotation.to_array())
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn drawn_mass_and_centre_of_mass_change_how_a_body_falls() {
        let cat = Catalogue::builtin();
        let model = cat.model(ObjectClass::MustardBottle);
        let tilted =
            Pose::from_parts(Vector::new(0.5, 0.0, TABLE_TOP_Z + 0.15), math::Rotation::from_rotation_x(0.5));
        let fall = |physics: Physics, body: BodyPhysics| {
            let mut sim = Simulation::with_physics(physics);
            sim.add_static(&table_and_floor());
            let id = sim.add_object_with(model, tilted, &body).unwrap();
            sim.step_until_asleep(2000);
            // Rapier folds a body's mass in at its first step.
            (sim.mass(id).unwrap(), sim.pose(id).unwrap())
        };
        let (m0, nominal) = fall(Physics::NOMINAL, BodyPhysics::NOMINAL);
        let (m1, _) = fall(Physics::NOMINAL, BodyPhysics { mass_scale: 1.5, com_offset: Vector::ZERO });
        assert!((m0 - model.mass).abs() < 1e-3 * model.mass, "{m0} vs {}", model.mass);
        assert!((m1 / m0 - 1.5).abs() < 1e-3, "{m1} / {m0}");
        let shifted = BodyPhysics { mass_scale: 1.0, com_offset: Vector::new(0.0, 0.03, 0.0) };
        let (_, off) = fall(Physics::NOMINAL, shifted);
        let (_, slippery) = fall(Physics { friction: 0.3, restitution: 0.2 }, BodyPhysics::NOMINAL);
        let apart = |a: &Pose, b: &Pose| {
            (a.translation - b.translation).length() > 1e-4
                || math::rotation_angle_between(a.rotation, b.rotation) > 1e-3
        };
        assert!(apart(&nominal, &off), "a shifted centre of mass changed nothing");
        assert!(apart(&nominal, &slippery), "other contact physics changed nothing");
    }

    #[test]
    fn suction_carries_and_release_drops() {
        let cat = Catalogue::builtin();
        let mut sim = Simulation::new();
        let object = drop_box(&mut sim, &cat, 0.2);
        sim.step_until_asleep(2000);
        let start = sim.pose(object).unwrap();
        // A kinematic cup touching the top face lifts the box 10 cm.
        let cup_pose = Pose::from_translation(start.translation + Vector::new(0.0, 0.0, 0.106));
        let cup = sim.add_kinematic(&[(Pose::IDENTITY, SharedShape::cuboid(0.01, 0.01, 0.001))], cup_pose);
        let suction = sim.attach(cup, object).unwrap();
        for i in 1..=120 {
            let lift = cup_pose.translation + Vector::new(0.0, 0.0, 0.1 * i as f32 / 120.0);
            sim.set_kinematic_target(cup, Pose::from_translation(lift)).unwrap();
            sim.step();
        }
        for _ in 0..60 {
            sim.step();
        }
        let held = sim.pose(object).unwrap().translation.z;
        assert!((held - (start.translation.z + 0.1)).abs() < 0.01, "held at {held}");
        sim.detach(suction);
        sim.remove(cup).unwrap();
        let report = sim.step_until_asleep(2000);
        assert!(report.asleep);
        let end = sim.pose(object).unwrap().translation.z;
        assert!(end < held - 0.05, "released box fell from {held} to {end}");
        assert!(matches!(sim.pose(cup), Err(WorldError::NoSuchBody(_))));
    }
}
