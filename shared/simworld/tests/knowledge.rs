//! What the world gives a robot acting on its belief in one process: exactly what the graph
//! gives it. Frames without the segmentation, no truth and no reset; the oracle regime alone
//! gets them.

use episode::{Belief, Observer, Regime, WorldPort};
use rand_chacha::ChaCha8Rng;
use scene::{Conditions, Scene};
use simworld::{SimWorld, run_episode};
use world::layout::pile_camera;
use world::{Catalogue, PlacedObject, Realism, RgbdFrame, WorldError};

const SEED: u64 = 100_007;

/// Perception that notes what it was shown and then sees nothing.
#[derive(Default)]
struct Witness {
    frames: Vec<RgbdFrame>,
}

impl Observer for Witness {
    fn observe(
        &mut self,
        _catalogue: &Catalogue,
        frame: &RgbdFrame,
        _prompt: &str,
        _shelf: &[PlacedObject],
        _rng: &mut ChaCha8Rng,
    ) -> Result<Belief, String> {
        self.frames.push(frame.clone());
        Err("a witness only looks".into())
    }
}

fn oracle_only(e: episode::execute::ExecError) -> bool {
    matches!(e, episode::execute::ExecError::World(WorldError::OracleOnly { .. }))
}

#[test]
fn a_robot_on_its_belief_gets_frames_without_segmentation_and_neither_truth_nor_reset() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, SEED).unwrap();
    let task = &scene.tasks[0];
    for realism in Realism::ALL {
        let conditions = Conditions::draw(realism, &cat, &scene, 0, 1).unwrap();
        let mut world = SimWorld::new(&cat, &scene, task, conditions.clone(), Regime::Belief).unwrap();
        let frame = world.look(&pile_camera()).unwrap();
        assert!(frame.segmentation.iter().all(|&s| s == 0), "{realism}: a look carried the segmentation");
        assert!(frame.depth.iter().any(|&d| d > 0.0));
        assert!(oracle_only(world.truth().unwrap_err()), "{realism}: the truth was given");
        assert!(oracle_only(world.reset().unwrap_err()), "{realism}: a reset was allowed");

        let mut oracle = SimWorld::new(&cat, &scene, task, conditions, Regime::Oracle).unwrap();
        assert!(oracle.look(&pile_camera()).unwrap().segmentation.iter().any(|&s| s != 0));
        assert!(oracle.truth().is_ok() && oracle.reset().is_ok());
    }
}

#[test]
fn an_episode_in_one_process_hands_perception_the_graphs_frame() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, SEED).unwrap();
    let mut planner = episode::RandomPlanner::default();
    let mut witness = Witness::default();
    let out =
        run_episode(&cat, &scene, 0, &mut planner, 1, Regime::Belief, Realism::Realistic, Some(&mut witness))
            .unwrap();
    assert_eq!(out.failure, Some(episode::Failure::NotPerceived));
    let [seen] = witness.frames.as_slice() else { panic!("perception saw {} frames", witness.frames.len()) };
    assert!(seen.segmentation.iter().all(|&s| s == 0), "perception was handed the segmentation");
    // The camera's frame as camera replay publishes it: the same bytes.
    let conditions = Conditions::draw(Realism::Realistic, &cat, &scene, 0, 1).unwrap();
    let mut message = msgs::zeroed::<msgs::RgbdFrame>();
    simworld::camera::render_frame(&cat, &scene, &conditions, &mut message, &mut Vec::new()).unwrap();
    assert_eq!(seen.depth, message.depth.to_vec());
    assert_eq!(seen.rgb, message.rgb.to_vec());
    assert_eq!(
        seen.camera.camera_to_world,
        pile_camera().camera_to_world,
        "labelled with the assumed camera"
    );
}
