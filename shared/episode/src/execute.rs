//! Execution in physics: the Panda as kinematic bodies that push what they touch, suction as a
//! fixed joint, and the pile, shelf contents and target as dynamic bodies.
//!
//! Each link with collision capsules is one kinematic body placed at its frame every step
//! (1/240 s) along the time-parameterised path, so the arm moves through the world at the speed
//! the trajectory gives (velocity limits scaled by [`VELOCITY_SCALE`]). A release waits
//! [`RELEASE_SETTLE_STEPS`] for the object to settle, as ReorientBot does.

use std::time::Instant;

use math::Pose;
use parry3d::shape::SharedShape;
use robot::collision::panda_capsules;
use robot::{Joints, Trajectory, panda};
use world::layout::{StaticPart, environment, table_and_floor};
use world::sim::{AttachmentId, BodyId, ScenePhysics};
use world::{Catalogue, ObjectModel, PlacedObject, Simulation, WorldError};

use crate::belief::Obstacle;

use crate::failure::Failure;
use crate::motion::{Plan, Segment};

/// Fraction of the joint velocity limits used when executing.
pub const VELOCITY_SCALE: f32 = 0.5;
/// Steps to wait after a release (2 s at 240 Hz).
pub const RELEASE_SETTLE_STEPS: usize = 480;
/// Steps a regrasp waits at most, after the release's settle and the retreat, for the scene to
/// come to rest before it looks at the object (2 s more at 240 Hz).
pub const REST_WAIT_STEPS: usize = 480;
/// A held object that drifts this far from where the cup holds it has been lost, m.
pub const GRASP_LOST_DRIFT: f32 = 0.02;
/// Suction takes hold of the object whose surface is within this distance of the cup's
/// centre when it is switched on, m; with none that close it holds nothing.
pub const SUCTION_REACH: f32 = 0.015;

/// The world being acted on.
pub struct Executor {
    sim: Simulation,
    links: Vec<(usize, BodyId)>,
    tip_body: BodyId,
    pile: Vec<(PlacedObject, BodyId)>,
    /// The pile objects' models, for suction's reach.
    models: Vec<world::ObjectModel>,
    target: usize,
    /// The pile index held, its attachment and where the cup holds it.
    held: Option<(usize, AttachmentId, Pose)>,
    /// Whether the cup ever took hold of another pile object than the target.
    pub held_other: bool,
    q: Joints,
    /// CPU time spent stepping physics, ms.
    pub sim_ms: f64,
}

impl Executor {
    /// The `pile` and `shelf` objects in physics with `physics`, the arm at home; `target` is
    /// the pile index of the object the task moves.
    pub fn new(
        catalogue: &Catalogue,
        pile_objects: &[PlacedObject],
        shelf_objects: &[PlacedObject],
        target: usize,
        physics: &ScenePhysics,
    ) -> Result<Self, WorldError> {
        let mut sim = Simulation::with_physics(physics.contacts);
        sim.add_static(&environment());
        let mut pile = Vec::with_capacity(pile_objects.len());
        let mut models = Vec::with_capacity(pile_objects.len());
        for (i, o) in pile_objects.iter().enumerate() {
            pile.push((*o, sim.add_object_with(catalogue.model(o.class), o.pose, physics.pile(i))?));
            models.push(catalogue.model(o.class).clone());
        }
        for (j, o) in shelf_objects.iter().enumerate() {
            sim.add_object_with(catalogue.model(o.class), o.pose, physics.shelf(j))?;
        }
        let q = panda::HOME;
        let frames = panda::frames(&q);
        let capsules = panda_capsules();
        let mut link_ids: Vec<usize> = capsules.iter().map(|c| c.link).collect();
        link_ids.dedup();
        let mut links = Vec::new();
        for link in link_ids {
            let shapes: Vec<(Pose, SharedShape)> = capsules
                .iter()
                .filter(|c| c.link == link)
                .map(|c| (Pose::IDENTITY, SharedShape::capsule(c.a, c.b, c.radius)))
                .collect();
            links.push((link, sim.add_kinematic(&shapes, frames[link])));
        }
        let tip_body = links.iter().find(|(l, _)| *l == panda::TIP).map(|(_, b)| *b).unwrap_or(links[0].1);
        Ok(Self { sim, links, tip_body, pile, models, target, held: None, held_other: false, q, sim_ms: 0.0 })
    }

    /// The arm's configuration.
    pub fn joints(&self) -> Joints {
        self.q
    }

    /// Current poses of the pile objects.
    pub fn pile_poses(&self) -> Result<Vec<PlacedObject>, WorldError> {
        self.pile
            .iter()
            .map(|(o, id)| Ok(PlacedObject { class: o.class, pose: self.sim.pose(*id)? }))
            .collect()
    }

    /// Current pose of the target.
    pub fn target_pose(&self) -> Result<Pose, WorldError> {
        self.sim.pose(self.pile[self.target].1)
    }

    /// Steps the world, the arm still, until every object is at rest or `max_steps` have
    /// passed; returns whether it came to rest. An object leaning on a neighbour can still be
    /// sliding when the release's settle ends, and a regrasp planned on where it was then
    /// grasps it somewhere else.
    pub fn wait_for_rest(&mut self, max_steps: usize) -> bool {
        let start = Instant::now();
        let report = self.sim.step_until_asleep(max_steps);
        self.sim_ms += start.elapsed().as_secs_f64() * 1e3;
        report.asleep
    }

    /// Executes a plan.
    pub fn run(&mut self, plan: &Plan) -> Result<(), ExecError> {
        for segment in &plan.segments {
            match segment {
                Segment::Path(path) => self.follow(path)?,
                Segment::Attach => self.attach()?,
                Segment::Release => self.release()?,
            }
        }
        Ok(())
    }

    /// Moves along `path`, each segment with a smoothstep profile (`s = 3 t^2 - 2 t^3`: zero
    /// velocity at every waypoint, so the held object is never jerked) stretched by 1.5 so the
    /// peak joint speed stays within the scaled velocity limits.
    fn follow(&mut self, path: &[Joints]) -> Result<(), ExecError> {
        let trajectory = Trajectory::from_path(path, &panda::LIMITS, VELOCITY_SCALE);
        let start = Instant::now();
        let result = self.follow_segments(&trajectory);
        self.sim_ms += start.elapsed().as_secs_f64() * 1e3;
        result
    }

    fn follow_segments(&mut self, trajectory: &Trajectory) -> Result<(), ExecError> {
        let (w, t) = (&trajectory.waypoints, &trajectory.times);
        for i in 1..w.len() {
            let duration = 1.5 * (t[i] - t[i - 1]);
            let steps = (duration / world::sim::DT).ceil().max(1.0) as usize;
            for k in 1..=steps {
                let tau = k as f32 / steps as f32;
                let s = tau * tau * (3.0 - 2.0 * tau);
                let q: Joints = std::array::from_fn(|j| w[i - 1][j] + s * (w[i][j] - w[i - 1][j]));
                self.set_arm(&q)?;
                self.sim.step();
                self.check_hold(&q)?;
            }
        }
        Ok(())
    }

    /// Fails with [`Failure::GraspLost`] when the held object has drifted from the cup.
    fn check_hold(&mut self, q: &Joints) -> Result<(), ExecError> {
        let Some((index, attachment, rel)) = self.held else { return Ok(()) };
        let expected = (panda::tip_pose(q) * rel).translation;
        if (self.sim.pose(self.pile[index].1)?.translation - expected).length() > GRASP_LOST_DRIFT {
            self.sim.detach(attachment);
            self.held = None;
            return Err(ExecError::Failed(Failure::GraspLost));
        }
        Ok(())
    }

    fn set_arm(&mut self, q: &Joints) -> Result<(), WorldError> {
        let frames = panda::frames(q);
        for (link, body) in &self.links {
            self.sim.set_kinematic_target(*body, frames[*link])?;
        }
        self.q = *q;
        Ok(())
    }

    /// Suction on: the cup holds the pile object nearest its centre, whichever it is, if one
    /// is within [`SUCTION_REACH`].
    fn attach(&mut self) -> Result<(), ExecError> {
        let tip = panda::tip_pose(&self.q);
        let mut nearest: Option<(usize, f32)> = None;
        for (i, (_, id)) in self.pile.iter().enumerate() {
            let pose = self.sim.pose(*id)?;
            let d = self.surface_distance(i, &pose, tip.translation);
            if d <= SUCTION_REACH && nearest.is_none_or(|(_, best)| d < best) {
                nearest = Some((i, d));
            }
        }
        let Some((index, _)) = nearest else { return Err(ExecError::Failed(Failure::SuctionMissed)) };
        let object = self.pile[index].1;
        let rel = tip.inv_mul(&self.sim.pose(object)?);
        let attachment = self.sim.attach(self.tip_body, object)?;
        self.held_other |= index != self.target;
        self.held = Some((index, attachment, rel));
        Ok(())
    }

    /// Distance from `point` to pile object `index` at `pose` (0 inside it).
    fn surface_distance(&self, index: usize, pose: &Pose, point: math::Vector) -> f32 {
        self.models[index]
            .parts_at(*pose)
            .map(|(p, shape)| shape.distance_to_point(&p, point, true))
            .fold(f32::INFINITY, f32::min)
    }

    fn release(&mut self) -> Result<(), ExecError> {
        if let Some((_, attachment, _)) = self.held.take() {
            self.sim.detach(attachment);
        }
        let start = Instant::now();
        for _ in 0..RELEASE_SETTLE_STEPS {
            self.sim.step();
        }
        self.sim_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }
}

/// Where an object of `model` released at `pose` comes to rest, as the robot foresees it with
/// the catalogue's physics (the world's own are not the robot's to know): its drop simulated alone for
/// up to [`RELEASE_SETTLE_STEPS`], among `obstacles` held fixed where they stand and, where
/// given, the arm at the release configuration `arm` (it stays there while the object
/// settles, and what tips over onto the cup is pushed by it). A sampled reorientation pose is
/// seldom a stable one (the median turn after a release was 33 deg), and the regrasp starts
/// from where the object settles. Falls back to `pose` if the simulation cannot take it (a
/// non-finite pose).
pub fn predicted_rest(
    model: &ObjectModel,
    obstacles: &[Obstacle],
    pose: &Pose,
    arm: Option<&Joints>,
) -> Pose {
    let mut sim = Simulation::new();
    sim.add_static(&table_and_floor());
    let others: Vec<StaticPart> = obstacles
        .iter()
        .flat_map(|o| &o.parts)
        .map(|(p, shape)| StaticPart { name: "obstacle", shape: shape.clone(), pose: *p, colour: [0, 0, 0] })
        .collect();
    sim.add_static(&others);
    if let Some(q) = arm {
        let frames = panda::frames(q);
        let links: Vec<StaticPart> = panda_capsules()
            .iter()
            .map(|c| StaticPart {
                name: "arm",
                shape: SharedShape::capsule(c.a, c.b, c.radius),
                pose: frames[c.link],
                colour: [0, 0, 0],
            })
            .collect();
        sim.add_static(&links);
    }
    let rest = sim.add_object(model, *pose).and_then(|id| {
        sim.step_until_asleep(RELEASE_SETTLE_STEPS);
        sim.pose(id)
    });
    rest.unwrap_or(*pose)
}

/// Why execution stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The episode failed for this reason.
    #[error("execution failed: {0}")]
    Failed(Failure),
    /// The simulation was misused (a bug, not an outcome).
    #[error(transparent)]
    World(#[from] WorldError),
}
