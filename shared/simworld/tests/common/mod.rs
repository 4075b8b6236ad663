//! Constructed scenes the integration tests share.

use math::Pose;
use scene::pile::PileReport;
use scene::task::{Wording, phrase};
use scene::{Reference, Scene, Task};
use world::{Catalogue, Face, Level, ObjectClass, PlacedObject, Shelf};

/// Scene `seed` with one sugar box at `pose` and one task: put it on the middle shelf facing
/// front. The seed names the episode's random streams.
pub fn one_box(cat: &Catalogue, seed: u64, pose: Pose) -> Scene {
    let class = ObjectClass::SugarBox;
    let (level, face) = (Level::Middle, Face::Front);
    let placement = Shelf::empty().find_placement(cat, class, level, face).unwrap();
    let task = Task {
        prompt: phrase(Wording { template: 1, ..Wording::CANONICAL }, Reference::Name, class, level, face),
        target_index: 0,
        target_class: class,
        reference: Reference::Name,
        level,
        face,
        wording: Wording { template: 1, ..Wording::CANONICAL },
        placement,
        visible_fraction: 1.0,
    };
    Scene {
        seed,
        pile_attempt: 0,
        objects: vec![PlacedObject { class, pose }],
        shelf_objects: vec![],
        visible: vec![1.0],
        tasks: vec![task],
        pile_report: PileReport::default(),
    }
}
