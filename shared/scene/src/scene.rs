//! A scene: a pile on the table, objects already on the shelf, and tasks, all from one seed.
//!
//! Seed use (see [`world::seed`]): pile attempt `a` draws from stream `Pile`, index `a`; the
//! shelf's contents from stream `Shelf`; task `i` from stream `Task`, index `i`. A pile that does
//! not come to rest (about 1 in 60) or has no eligible target is replaced by the next attempt,
//! so every seed yields a settled scene with tasks.

use math::quat_to_xyzw;
use rand::RngExt;
use serde_json::{Value, json};

use crate::pile::{PileReport, generate_pile};
use crate::task::{Task, eligible_targets, generate_task};
use world::catalogue::{Catalogue, ObjectClass};
use world::layout::{environment, pile_camera};
use world::render::{RgbdFrame, SEGMENT_SHELF_OBJECT, SceneRenderer, segment_of_pile_object};
use world::seed::{Stream, rng_for};
use world::shelf::{Face, Level, Shelf};
use world::{PlacedObject, WorldError, pose_json};

/// Tasks drawn per scene.
pub const TASKS_PER_SCENE: usize = 4;
/// Pile attempts before a seed is given up.
pub const MAX_PILE_ATTEMPTS: u32 = 16;
/// Objects put on the shelf before the tasks, per compartment (drawn from 0 to this).
pub const MAX_SHELF_OBJECTS_PER_LEVEL: usize = 2;

/// A generated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The seed everything was derived from.
    pub seed: u64,
    /// Which pile attempt produced the pile.
    pub pile_attempt: u32,
    /// The pile on the table.
    pub objects: Vec<PlacedObject>,
    /// Objects standing on the shelf before any task.
    pub shelf_objects: Vec<PlacedObject>,
    /// Visible fraction of each pile object from the camera.
    pub visible: Vec<f32>,
    /// The tasks.
    pub tasks: Vec<Task>,
    /// How pile generation went.
    pub pile_report: PileReport,
}

impl Scene {
    /// Generates the scene of `seed`.
    pub fn generate(catalogue: &Catalogue, seed: u64) -> Result<Self, WorldError> {
        let shelf_objects = populate_shelf(catalogue, seed)?;
        let shelf = Shelf::with_objects(catalogue, &shelf_objects);
        for attempt in 0..MAX_PILE_ATTEMPTS {
            let pile = generate_pile(catalogue, &mut rng_for(seed, Stream::Pile, attempt as u64))?;
            if !pile.report.settled {
                continue;
            }
            let mut scene = Scene {
                seed,
                pile_attempt: attempt,
                objects: pile.objects,
                shelf_objects: shelf_objects.clone(),
                visible: Vec::new(),
                tasks: Vec::new(),
                pile_report: pile.report,
            };
            scene.visible = scene.visible_fractions(catalogue);
            if eligible_targets(&scene.objects, &scene.visible).is_empty() {
                continue;
            }
            for i in 0..TASKS_PER_SCENE {
                let mut rng = rng_for(seed, Stream::Task, i as u64);
                if let Some(task) =
                    generate_task(catalogue, &scene.objects, &scene.visible, &shelf, &mut rng)?
                {
                    scene.tasks.push(task);
                }
            }
            return Ok(scene);
        }
        Err(WorldError::NoUsablePile { seed, attempts: MAX_PILE_ATTEMPTS })
    }

    /// Task `index`, or an error that says how many there are.
    pub fn task(&self, index: usize) -> Result<&Task, WorldError> {
        self.tasks.get(index).ok_or(WorldError::TaskIndex { index, count: self.tasks.len(), seed: self.seed })
    }

    /// The shelf with its pre-placed objects.
    pub fn shelf(&self, catalogue: &Catalogue) -> Shelf {
        Shelf::with_objects(catalogue, &self.shelf_objects)
    }

    /// Everything visible: environment, pile (segments `i + 1`) and shelf objects.
    pub fn renderer(&self, catalogue: &Catalogue) -> SceneRenderer {
        let mut r = SceneRenderer::new();
        r.add_static(&environment());
        for (i, o) in self.objects.iter().enumerate() {
            r.add_object(catalogue.model(o.class), o.pose, segment_of_pile_object(i), None);
        }
        for o in &self.shelf_objects {
            r.add_object(catalogue.model(o.class), o.pose, SEGMENT_SHELF_OBJECT, None);
        }
        r
    }

    /// The top-down camera's frame of this scene.
    pub fn camera_frame(&self, catalogue: &Catalogue) -> RgbdFrame {
        self.renderer(catalogue).render(&pile_camera())
    }

    /// Visible fraction of each pile object: its pixels in the camera frame over the pixels it
    /// would cover alone.
    pub fn visible_fractions(&self, catalogue: &Catalogue) -> Vec<f32> {
        let camera = pile_camera();
        let renderer = self.renderer(catalogue);
        let frame = renderer.render(&camera);
        (0..self.objects.len())
            .map(|i| {
                let segment = segment_of_pile_object(i);
                let seen = frame.segmentation.iter().filter(|&&s| s == segment).count();
                let alone = renderer.unoccluded_pixels(&camera, segment);
                if alone == 0 { 0.0 } else { seen as f32 / alone as f32 }
            })
            .collect()
    }

    /// The scene as JSON: `{"seed", "objects": [{"class", "position", "quaternion"}], "tasks":
    /// [{"prompt", "target_index", "level", "face", "placement": {...}, ...}], ...}`.
    /// Quaternions are `[x, y, z, w]`.
    pub fn to_json(&self) -> Value {
        let objects = |list: &[PlacedObject]| -> Vec<Value> {
            list.iter().map(|o| json!({ "class": o.class.ycb_id(), "position": o.pose.translation.to_array(), "quaternion": quat_to_xyzw(o.pose.rotation) })).collect()
        };
        let tasks: Vec<Value> = self
            .tasks
            .iter()
            .map(|t| {
                json!({
                    "prompt": t.prompt,
                    "target_index": t.target_index,
                    "target_class": t.target_class.ycb_id(),
                    "reference": t.reference,
                    "level": t.level,
                    "face": t.face,
                    "template": t.wording.template,
                    "held_out_template": t.wording.held_out(),
                    "visible_fraction": t.visible_fraction,
                    "placement": pose_json(&t.placement),
                })
            })
            .collect();
        json!({
            "seed": self.seed,
            "pile_attempt": self.pile_attempt,
            "objects": objects(&self.objects),
            "shelf_objects": objects(&self.shelf_objects),
            "tasks": tasks,
            "pile": self.pile_report,
        })
    }
}

/// Distractors already on the shelf: 0 to [`MAX_SHELF_OBJECTS_PER_LEVEL`] per compartment,
/// placed by the same grid search as the targets. A filler that finds no spot is left out.
fn populate_shelf(catalogue: &Catalogue, seed: u64) -> Result<Vec<PlacedObject>, WorldError> {
    let mut rng = rng_for(seed, Stream::Shelf, 0);
    let distractors: Vec<ObjectClass> = ObjectClass::ALL.into_iter().filter(|c| !c.is_target()).collect();
    let mut shelf = Shelf::empty();
    for level in Level::ALL {
        let count = rng.random_range(0..=MAX_SHELF_OBJECTS_PER_LEVEL);
        for _ in 0..count {
            let class = distractors[rng.random_range(0..distractors.len())];
            let face = Face::ALL[rng.random_range(0..Face::ALL.len())];
            match shelf.place(catalogue, class, level, face) {
                Ok(_) | Err(WorldError::NoPlacement { .. }) => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(shelf.objects().copied().collect())
}
