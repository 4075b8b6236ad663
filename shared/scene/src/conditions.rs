//! What a real cell varies and its robot does not know, drawn per episode in the realistic
//! world: the camera's noise ([`world::sensor`]) and lighting, the camera's true pose (the
//! robot's hand-eye calibration is off by a little), and the physics of the contacts and of
//! each object. The ideal world draws nothing: an exact camera where the robot assumes it, the
//! catalogue's physics.
//!
//! Seeds: everything comes from the scene seed's [`Stream::World`], indexed as the episode
//! (`task_index << 32 | episode_seed`); frame `look` of an episode (0 the camera's first
//! frame, then each look the robot asks for) draws its noise from its own generator, so the
//! same episode renders the same bytes in every process that renders it.
//!
//! The pile was generated and settled with the catalogue's physics; under an episode's own it
//! can slide or topple (a centre of mass moved, less friction), so the episode starts from it
//! settled again in those physics ([`Conditions::at_rest`]): the pile as a real cell would show
//! it to its camera, and what the world simulates from.
//!
//! Ranges (docs/reference.md, section 13): friction scaled by U[0.7, 1.3] and masses by
//! U[0.5, 1.5] (Andrychowicz et al. 2020, Table 1); restitution U[0, 0.2]; centres of mass
//! shifted by up to 15% of the object's half-size along each axis (a part-filled container);
//! the camera off by N(0, 2 mm) per axis and N(0, 0.2 deg) about each axis, clipped at three
//! standard deviations; the lighting's gain U[0.85, 1.15].

use math::{Pose, Rotation, Vector};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use vision::CameraModel;
use world::layout::pile_camera;
use world::render::RgbdFrameMut;
use world::seed::{Stream, rng_for, splitmix64};
use world::sensor::SensorModel;
use world::sim::{BodyPhysics, Physics, ScenePhysics};
use world::{Catalogue, PlacedObject, Realism, RgbdFrame, SceneRenderer, WorldError};

use crate::Scene;
use crate::pile::settle_in;

/// Standard deviation of the camera's position error, per axis, m.
pub const CALIBRATION_SIGMA_M: f32 = 0.002;
/// Standard deviation of the camera's rotation error, about each axis, degrees.
pub const CALIBRATION_SIGMA_DEG: f32 = 0.2;
/// Range of the friction's scale.
pub const FRICTION_SCALE: (f32, f32) = (0.7, 1.3);
/// Range of each object's mass scale.
pub const MASS_SCALE: (f32, f32) = (0.5, 1.5);
/// Range of the restitution.
pub const RESTITUTION: (f32, f32) = (0.0, 0.2);
/// Largest centre-of-mass shift, as a share of the object's half-size along each axis.
pub const COM_SHIFT: f32 = 0.15;
/// Range of the lighting's gain.
pub const LIGHTING_GAIN: (f32, f32) = (0.85, 1.15);

/// An episode's world as it really is.
#[derive(Clone, Debug, PartialEq)]
pub struct Conditions {
    /// Which world drew it.
    pub realism: Realism,
    /// The camera's errors (None: an exact camera).
    pub sensor: Option<SensorModel>,
    /// The true camera relative to the one the robot assumes: `true = assumed * calibration`.
    pub calibration: Pose,
    /// The physics the world simulates.
    pub physics: ScenePhysics,
    /// The seed of the frames' noise.
    frames_seed: u64,
    /// The pile at rest in these physics (None: as generated).
    pile: Option<Vec<PlacedObject>>,
}

impl Conditions {
    /// The ideal world: an exact camera where the robot assumes it, the catalogue's physics.
    pub fn ideal() -> Self {
        Conditions {
            realism: Realism::Ideal,
            sensor: None,
            calibration: Pose::IDENTITY,
            physics: ScenePhysics::nominal(),
            frames_seed: 0,
            pile: None,
        }
    }

    /// What `realism` draws for task `task_index` of `scene` in the episode with seed
    /// `episode_seed`, and the pile settled in it. Fails only for a scene whose poses are not
    /// finite.
    pub fn draw(
        realism: Realism,
        catalogue: &Catalogue,
        scene: &Scene,
        task_index: usize,
        episode_seed: u64,
    ) -> Result<Self, WorldError> {
        if realism == Realism::Ideal {
            return Ok(Conditions::ideal());
        }
        let index = ((task_index as u64) << 32) | (episode_seed & 0xffff_ffff);
        let mut rng = rng_for(scene.seed, Stream::World, index);
        let frames_seed = rng.random::<u64>();
        let gain = uniform(&mut rng, LIGHTING_GAIN);
        let sensor = SensorModel { gain, ..SensorModel::STRUCTURED_LIGHT };
        let offset = Vector::new(
            clipped_normal(&mut rng, CALIBRATION_SIGMA_M),
            clipped_normal(&mut rng, CALIBRATION_SIGMA_M),
            clipped_normal(&mut rng, CALIBRATION_SIGMA_M),
        );
        let turn = CALIBRATION_SIGMA_DEG.to_radians();
        let axis_angle = Vector::new(
            clipped_normal(&mut rng, turn),
            clipped_normal(&mut rng, turn),
            clipped_normal(&mut rng, turn),
        );
        let calibration = Pose::from_parts(offset, Rotation::from_scaled_axis(axis_angle));
        let contacts = Physics {
            friction: world::sim::FRICTION * uniform(&mut rng, FRICTION_SCALE),
            restitution: uniform(&mut rng, RESTITUTION),
        };
        let mut body = |o: &PlacedObject| {
            let half = catalogue.model(o.class).local_aabb.half_extents();
            let mut shift = || COM_SHIFT * (2.0 * rng.random::<f32>() - 1.0);
            let com_offset = Vector::new(shift() * half.x, shift() * half.y, shift() * half.z);
            BodyPhysics { mass_scale: uniform(&mut rng, MASS_SCALE), com_offset }
        };
        let pile = scene.objects.iter().map(&mut body).collect();
        let shelf = scene.shelf_objects.iter().map(&mut body).collect();
        let physics = ScenePhysics { contacts, pile, shelf };
        let mut at_rest = scene.objects.clone();
        settle_in(catalogue, &mut at_rest, &physics)?;
        Ok(Conditions {
            realism,
            sensor: Some(sensor),
            calibration,
            physics,
            frames_seed,
            pile: Some(at_rest),
        })
    }

    /// `scene` as the episode finds it: its pile at rest in the episode's physics (the ideal
    /// world's is the scene as generated).
    pub fn at_rest(&self, scene: &Scene) -> Scene {
        match &self.pile {
            Some(pile) => Scene { objects: pile.clone(), ..scene.clone() },
            None => scene.clone(),
        }
    }

    /// What the camera sees of `scene` in this episode ([`Conditions::at_rest`]).
    pub fn renderer(&self, catalogue: &Catalogue, scene: &Scene) -> SceneRenderer {
        self.at_rest(scene).renderer(catalogue)
    }

    /// Where a camera the robot places at `assumed` really is.
    pub fn true_camera(&self, assumed: &CameraModel) -> CameraModel {
        CameraModel { camera_to_world: assumed.camera_to_world * self.calibration, ..*assumed }
    }

    /// Frame `look` of the episode from the camera the robot assumes at `assumed`: rendered by
    /// `renderer` from where the camera really is, with the camera's errors, labelled with the
    /// assumed camera (what the robot believes took it). The segmentation is the render's
    /// truth.
    pub fn observe(&self, renderer: &SceneRenderer, assumed: &CameraModel, look: u64) -> RgbdFrame {
        let mut frame = RgbdFrame::new(*assumed);
        // The buffers are sized for the camera, so the length checks cannot fail.
        let _ = self.observe_into(renderer, assumed, frame.as_mut(), look);
        frame
    }

    /// The episode's first frame, the pile camera's (look 0), as [`Conditions::observe`] takes
    /// it of `scene` at rest.
    pub fn camera_frame(&self, catalogue: &Catalogue, scene: &Scene) -> RgbdFrame {
        self.observe(&self.renderer(catalogue, scene), &pile_camera(), 0)
    }

    /// [`Conditions::observe`] into caller-owned buffers.
    pub fn observe_into(
        &self,
        renderer: &SceneRenderer,
        assumed: &CameraModel,
        out: RgbdFrameMut<'_>,
        look: u64,
    ) -> Result<(), WorldError> {
        let RgbdFrameMut { rgb, depth, segmentation } = out;
        renderer.render_into(&self.true_camera(assumed), RgbdFrameMut { rgb, depth, segmentation })?;
        if let Some(sensor) = &self.sensor {
            let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(self.frames_seed ^ splitmix64(look)));
            sensor.apply(&assumed.intrinsics, rgb, depth, &mut rng)?;
        }
        Ok(())
    }
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f32, f32)) -> f32 {
    lo + (hi - lo) * rng.random::<f32>()
}

/// N(0, sigma^2), clipped at three standard deviations.
fn clipped_normal(rng: &mut ChaCha8Rng, sigma: f32) -> f32 {
    let z: f32 = StandardNormal.sample(rng);
    sigma * z.clamp(-3.0, 3.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_episodes_of_one_scene_draw_different_worlds_and_one_draws_the_same_twice() {
        let catalogue = Catalogue::builtin();
        let scene = Scene::generate(&catalogue, 100_003).unwrap();
        let a = Conditions::draw(Realism::Realistic, &catalogue, &scene, 0, 1).unwrap();
        let b = Conditions::draw(Realism::Realistic, &catalogue, &scene, 0, 2).unwrap();
        assert_eq!(a, Conditions::draw(Realism::Realistic, &catalogue, &scene, 0, 1).unwrap());
        assert_ne!(a.physics, b.physics);
        assert_ne!(a.calibration, b.calibration);
        assert_eq!(a.physics.pile.len(), scene.objects.len());
        for c in [&a, &b] {
            let f = c.physics.contacts.friction / world::sim::FRICTION;
            assert!((FRICTION_SCALE.0..=FRICTION_SCALE.1).contains(&f), "{f}");
            assert!(c.physics.pile.iter().all(|p| (MASS_SCALE.0..=MASS_SCALE.1).contains(&p.mass_scale)));
            let t = c.calibration.translation.length();
            assert!(t > 0.0 && t < 3.0 * 3f32.sqrt() * CALIBRATION_SIGMA_M + 1e-6, "{t}");
        }
        assert_eq!(Conditions::draw(Realism::Ideal, &catalogue, &scene, 0, 1).unwrap(), Conditions::ideal());
    }

    #[test]
    fn a_frame_is_the_same_bytes_twice_and_labelled_with_the_assumed_camera() {
        let catalogue = Catalogue::builtin();
        let scene = Scene::generate(&catalogue, 100_003).unwrap();
        let c = Conditions::draw(Realism::Realistic, &catalogue, &scene, 0, 1).unwrap();
        let renderer = scene.renderer(&catalogue);
        let camera = pile_camera();
        let (first, again, second) = (
            c.observe(&renderer, &camera, 0),
            c.observe(&renderer, &camera, 0),
            c.observe(&renderer, &camera, 1),
        );
        assert_eq!((&first.rgb, &first.depth), (&again.rgb, &again.depth));
        assert_ne!(first.depth, second.depth, "each look draws its own noise");
        assert_eq!(first.camera.camera_to_world, camera.camera_to_world);
        let exact = Conditions::ideal().observe(&renderer, &camera, 0);
        assert_eq!(exact.depth, scene.camera_frame(&catalogue).depth);
        assert_ne!(exact.depth, first.depth);
    }

    #[test]
    fn an_episode_starts_from_its_pile_at_rest_in_its_own_physics_and_the_camera_sees_that() {
        let catalogue = Catalogue::builtin();
        // Scene 100003's pile, settled with the catalogue's physics, slides by centimetres
        // under task 0's episode 0 physics.
        let scene = Scene::generate(&catalogue, 100_003).unwrap();
        let target = scene.tasks[0].target_index;
        let c = Conditions::draw(Realism::Realistic, &catalogue, &scene, 0, 0).unwrap();
        let at_rest = c.at_rest(&scene);
        let moved = |a: &[PlacedObject], b: &[PlacedObject], i: usize| {
            (a[i].pose.translation - b[i].pose.translation).length()
        };
        assert!(moved(&scene.objects, &at_rest.objects, target) > 0.02, "the pile slides in these physics");
        // Settled again in the same physics, it stays where it is.
        let mut again = at_rest.objects.clone();
        crate::pile::reseat_with(&catalogue, &mut again, &c.physics).unwrap();
        for i in 0..again.len() {
            assert!(moved(&again, &at_rest.objects, i) < 0.005, "object {i}");
        }
        // The camera's frame is of the pile at rest, not as generated.
        let seen = c.camera_frame(&catalogue, &scene);
        let of = |objects: &Scene| c.observe(&objects.renderer(&catalogue), &pile_camera(), 0);
        assert_eq!(seen.segmentation, of(&at_rest).segmentation);
        assert_ne!(seen.segmentation, of(&scene).segmentation);
        // The ideal world's is the scene as generated.
        assert_eq!(Conditions::ideal().at_rest(&scene).objects, scene.objects);
    }
}
