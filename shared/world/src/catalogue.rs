//! The twelve YCB objects: names, masses, colours and compound convex collision shapes.
//!
//! Every model lives in its canonical upright frame: z up, origin at the centre of its bounding
//! box, and the front (label) face pointing along -y. Facing "front" on the shelf therefore
//! means the label looks out of the shelf toward the robot. Sizes follow the YCB tables; the
//! built-in shapes keep what matters for suction reorientation: flat faces, bottle caps that
//! make a bottle unstable upside down, the pitcher's handle and the drill's handle and battery.

use std::collections::BTreeMap;
use std::f32::consts::FRAC_PI_2;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

use math::{Pose, Rotation, Vector};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::query;
use parry3d::shape::{Shape, SharedShape};
use serde::{Deserialize, Serialize};

use crate::WorldError;
use crate::mesh;

/// One of the catalogue's objects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum ObjectClass {
    /// 003 cracker box.
    CrackerBox,
    /// 004 sugar box.
    SugarBox,
    /// 005 tomato soup can.
    TomatoSoupCan,
    /// 006 mustard bottle.
    MustardBottle,
    /// 007 tuna fish can.
    TunaFishCan,
    /// 008 pudding box.
    PuddingBox,
    /// 009 gelatin box.
    GelatinBox,
    /// 010 potted meat can.
    PottedMeatCan,
    /// 019 pitcher base.
    PitcherBase,
    /// 021 bleach cleanser.
    BleachCleanser,
    /// 035 power drill.
    PowerDrill,
    /// 036 wood block.
    WoodBlock,
}

impl ObjectClass {
    /// Every object, in YCB id order.
    pub const ALL: [ObjectClass; 12] = [
        Self::CrackerBox,
        Self::SugarBox,
        Self::TomatoSoupCan,
        Self::MustardBottle,
        Self::TunaFishCan,
        Self::PuddingBox,
        Self::GelatinBox,
        Self::PottedMeatCan,
        Self::PitcherBase,
        Self::BleachCleanser,
        Self::PowerDrill,
        Self::WoodBlock,
    ];

    /// The six reorientation targets of ReorientBot and ReorientDiff.
    pub const TARGETS: [ObjectClass; 6] = [
        Self::CrackerBox,
        Self::SugarBox,
        Self::MustardBottle,
        Self::PitcherBase,
        Self::BleachCleanser,
        Self::PowerDrill,
    ];

    /// The YCB id, also the folder name of its mesh: `003_cracker_box`.
    pub fn ycb_id(self) -> &'static str {
        match self {
            Self::CrackerBox => "003_cracker_box",
            Self::SugarBox => "004_sugar_box",
            Self::TomatoSoupCan => "005_tomato_soup_can",
            Self::MustardBottle => "006_mustard_bottle",
            Self::TunaFishCan => "007_tuna_fish_can",
            Self::PuddingBox => "008_pudding_box",
            Self::GelatinBox => "009_gelatin_box",
            Self::PottedMeatCan => "010_potted_meat_can",
            Self::PitcherBase => "019_pitcher_base",
            Self::BleachCleanser => "021_bleach_cleanser",
            Self::PowerDrill => "035_power_drill",
            Self::WoodBlock => "036_wood_block",
        }
    }

    /// The name a sentence uses: "cracker box".
    pub fn spoken_name(self) -> &'static str {
        match self {
            Self::CrackerBox => "cracker box",
            Self::SugarBox => "sugar box",
            Self::TomatoSoupCan => "tomato soup can",
            Self::MustardBottle => "mustard bottle",
            Self::TunaFishCan => "tuna can",
            Self::PuddingBox => "pudding box",
            Self::GelatinBox => "gelatin box",
            Self::PottedMeatCan => "potted meat can",
            Self::PitcherBase => "pitcher",
            Self::BleachCleanser => "bleach cleanser",
            Self::PowerDrill => "power drill",
            Self::WoodBlock => "wood block",
        }
    }

    /// The names sentences use for it, [`ObjectClass::spoken_name`] first (at most
    /// [`crate::instruction::MAX_NAMES`]).
    pub fn spoken_names(self) -> &'static [&'static str] {
        match self {
            Self::CrackerBox => &["cracker box", "crackers", "cheez-it box"],
            Self::SugarBox => &["sugar box", "sugar", "domino sugar box"],
            Self::TomatoSoupCan => &["tomato soup can", "soup can", "can of tomato soup"],
            Self::MustardBottle => &["mustard bottle", "mustard", "bottle of mustard"],
            Self::TunaFishCan => &["tuna can", "tuna fish can", "can of tuna"],
            Self::PuddingBox => &["pudding box", "pudding", "box of pudding"],
            Self::GelatinBox => &["gelatin box", "gelatin", "jell-o box"],
            Self::PottedMeatCan => &["potted meat can", "potted meat", "spam can"],
            Self::PitcherBase => &["pitcher", "jug", "water pitcher"],
            Self::BleachCleanser => &["bleach cleanser", "cleanser", "bleach bottle"],
            Self::PowerDrill => &["power drill", "electric drill"],
            Self::WoodBlock => &["wood block", "wooden block", "block of wood"],
        }
    }

    /// Mass in kilograms (YCB tables; the pitcher as ReorientBot uses it).
    pub fn mass(self) -> f32 {
        match self {
            Self::CrackerBox => 0.411,
            Self::SugarBox => 0.514,
            Self::TomatoSoupCan => 0.349,
            Self::MustardBottle => 0.603,
            Self::TunaFishCan => 0.171,
            Self::PuddingBox => 0.187,
            Self::GelatinBox => 0.097,
            Self::PottedMeatCan => 0.370,
            Self::PitcherBase => 0.244,
            Self::BleachCleanser => 1.131,
            Self::PowerDrill => 0.895,
            Self::WoodBlock => 0.729,
        }
    }

    /// Whether the object is one of the six reorientation targets.
    pub fn is_target(self) -> bool {
        Self::TARGETS.contains(&self)
    }

    /// Index in [`ObjectClass::ALL`] (the one-hot position the learned models use).
    pub fn index(self) -> usize {
        self as usize
    }

    fn known_list() -> String {
        Self::ALL.iter().map(|c| c.ycb_id()).collect::<Vec<_>>().join(", ")
    }
}

impl fmt::Display for ObjectClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ycb_id())
    }
}

impl FromStr for ObjectClass {
    type Err = WorldError;

    /// Accepts the YCB id (`003_cracker_box`), the id without its number (`cracker_box`) or the
    /// spoken name (`cracker box`).
    fn from_str(s: &str) -> Result<Self, WorldError> {
        let key = s.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|c| {
                let id = c.ycb_id();
                key == id || key == id[4..] || key == c.spoken_name() || key == id[4..].replace('_', " ")
            })
            .ok_or_else(|| WorldError::UnknownObject { name: s.to_string(), known: Self::known_list() })
    }
}

impl From<ObjectClass> for String {
    fn from(c: ObjectClass) -> String {
        c.ycb_id().to_string()
    }
}

impl TryFrom<String> for ObjectClass {
    type Error = WorldError;
    fn try_from(s: String) -> Result<Self, WorldError> {
        s.parse()
    }
}

/// RGB colour, 0-255 per channel.
pub type Colour = [u8; 3];

/// One convex piece of an object, placed in the object frame.
#[derive(Clone)]
pub struct Part {
    /// A convex shape (cuboid, cylinder or convex polyhedron).
    pub shape: SharedShape,
    /// Where the piece sits in the object frame.
    pub pose: Pose,
    /// Base colour.
    pub colour: Colour,
    /// Whether the front (label) face of this piece is drawn in the label colour.
    pub labelled: bool,
}

/// A catalogue object: its parts, mass, colours and derived shape data.
#[derive(Clone)]
pub struct ObjectModel {
    /// Which object.
    pub class: ObjectClass,
    /// Convex parts in the object frame.
    pub parts: Vec<Part>,
    /// Mass, kg.
    pub mass: f32,
    /// Colour of the front (label) face.
    pub label_colour: Colour,
    /// Bounding box in the object frame.
    pub local_aabb: Aabb,
    /// Where the model came from: `"builtin"` or the mesh path.
    pub source: String,
}

/// The front (label) face's outward normal in the object frame.
pub const FRONT: Vector = Vector::new(0.0, -1.0, 0.0);

impl ObjectModel {
    /// Builds a model from parts given in any frame: the parts are shifted so that the origin is
    /// the centre of their bounding box.
    fn from_parts(class: ObjectClass, mut parts: Vec<Part>, label_colour: Colour, source: String) -> Self {
        let aabb = parts_aabb(&parts);
        let shift = -aabb.center();
        for p in &mut parts {
            p.pose.translation += shift;
        }
        let local_aabb = parts_aabb(&parts);
        Self { class, parts, mass: class.mass(), label_colour, local_aabb, source }
    }

    /// Sum of the parts' volumes, m^3 (overlaps counted twice; the built-in parts barely overlap).
    pub fn volume(&self) -> f32 {
        self.parts.iter().map(|p| p.shape.mass_properties(1.0).mass()).sum()
    }

    /// Density that gives the catalogue mass, kg/m^3.
    pub fn density(&self) -> f32 {
        self.mass / self.volume().max(1e-9)
    }

    /// Height of the object-frame origin above a supporting plane when the object rests upright
    /// on it: `-aabb.min.z`.
    pub fn rest_height(&self) -> f32 {
        -self.local_aabb.mins.z
    }

    /// The parts placed in the world with the object at `pose`.
    ///
    /// Queries go part by part rather than through a parry `Compound`: in parry 0.31 a compound's
    /// BVH ray cast missed hits that its own parts report.
    pub fn parts_at(&self, pose: Pose) -> impl Iterator<Item = (Pose, &SharedShape)> + '_ {
        self.parts.iter().map(move |p| (pose * p.pose, &p.shape))
    }

    /// The object held with the tip frame at `tip` while it is at `object`: its parts in the
    /// tip frame, as the robot's collision checker takes a held object.
    pub fn held_at(&self, object: &Pose, tip: &Pose) -> robot::Attached {
        let to_object = tip.inv_mul(object);
        robot::Attached { parts: self.parts.iter().map(|p| (to_object * p.pose, p.shape.clone())).collect() }
    }

    /// Tight world bounding box with the object at `pose` (the union of the parts' boxes).
    pub fn world_aabb(&self, pose: Pose) -> Aabb {
        let mut aabb = Aabb::new_invalid();
        for (part_pose, shape) in self.parts_at(pose) {
            aabb.merge(&shape.compute_aabb(&part_pose));
        }
        aabb
    }

    /// Smallest distance between the object at `pose` and `other` at `other_pose` (0 when they
    /// touch or overlap); `None` when parry cannot compute it for some pair of shapes.
    pub fn distance_to(&self, pose: Pose, other: &dyn Shape, other_pose: &Pose) -> Option<f32> {
        let mut best = f32::MAX;
        for (part_pose, shape) in self.parts_at(pose) {
            best = best.min(query::distance(&part_pose, shape.as_ref(), other_pose, other).ok()?.distance);
        }
        Some(best)
    }

    /// Radius of the bounding sphere about the origin, m.
    pub fn bounding_radius(&self) -> f32 {
        self.local_aabb.half_extents().length()
    }
}

fn parts_aabb(parts: &[Part]) -> Aabb {
    let mut aabb = Aabb::new_invalid();
    for p in parts {
        aabb.merge(&p.shape.compute_aabb(&p.pose));
    }
    aabb
}

fn cuboid(center: [f32; 3], half: [f32; 3], colour: Colour) -> Part {
    Part {
        shape: SharedShape::cuboid(half[0], half[1], half[2]),
        pose: Pose::from_translation(center.into()),
        colour,
        labelled: true,
    }
}

/// Cylinder along the object's z axis (parry's cylinders run along y).
fn cylinder_z(center: [f32; 3], radius: f32, half_height: f32, colour: Colour) -> Part {
    Part {
        shape: SharedShape::cylinder(half_height, radius),
        pose: Pose::from_parts(center.into(), Rotation::from_rotation_x(FRAC_PI_2)),
        colour,
        labelled: true,
    }
}

/// Cylinder along the object's x axis.
fn cylinder_x(center: [f32; 3], radius: f32, half_length: f32, colour: Colour) -> Part {
    Part {
        shape: SharedShape::cylinder(half_length, radius),
        pose: Pose::from_parts(center.into(), Rotation::from_rotation_z(-FRAC_PI_2)),
        colour,
        labelled: true,
    }
}

/// Points of a rounded rectangle `[-hx, hx] x [-hy, hy]` (corner radius `r`) at height `z`,
/// shifted by `dx` along x.
fn rounded_rect(hx: f32, hy: f32, r: f32, z: f32, dx: f32) -> Vec<Vector> {
    let mut pts = Vec::new();
    for (i, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].into_iter().enumerate() {
        for k in 0..=4 {
            let a = (i as f32 + k as f32 / 4.0) * FRAC_PI_2;
            let (cx, cy): (f32, f32) = (sx * (hx - r), sy * (hy - r));
            pts.push(Vector::new(dx + cx + r * a.cos(), cy + r * a.sin(), z));
        }
    }
    pts
}

/// Convex hull of two rounded rectangles: a bottle body with a tapered shoulder.
fn bottle_body(bottom: (f32, f32, f32), shoulder_z: f32, top: (f32, f32, f32, f32), colour: Colour) -> Part {
    let (hx, hy, r) = bottom;
    let (thx, thy, tz, tdx) = top;
    let mut pts = rounded_rect(hx, hy, r, 0.0, 0.0);
    pts.extend(rounded_rect(hx, hy, r, shoulder_z, 0.0));
    pts.extend(rounded_rect(thx, thy, r.min(thx).min(thy) * 0.9, tz, tdx));
    let shape = SharedShape::convex_hull(&pts).unwrap_or_else(|| SharedShape::cuboid(hx, hy, 0.5 * tz));
    Part { shape, pose: Pose::IDENTITY, colour, labelled: true }
}

fn builtin_model(class: ObjectClass) -> ObjectModel {
    use ObjectClass as C;
    // Sizes: width along x, depth along y (the label face is width x height), height along z.
    let (parts, label) = match class {
        C::CrackerBox => (vec![cuboid([0.0; 3], [0.079, 0.030, 0.105], [200, 30, 30])], [250, 200, 40]),
        C::SugarBox => (vec![cuboid([0.0; 3], [0.0445, 0.019, 0.0875], [235, 205, 60])], [250, 250, 245]),
        C::WoodBlock => (vec![cuboid([0.0; 3], [0.0425, 0.0425, 0.100], [190, 150, 100])], [120, 80, 45]),
        C::PuddingBox => (vec![cuboid([0.0; 3], [0.055, 0.0175, 0.0445], [120, 80, 40])], [240, 220, 180]),
        C::GelatinBox => (vec![cuboid([0.0; 3], [0.0425, 0.014, 0.0365], [220, 60, 90])], [250, 240, 240]),
        C::PottedMeatCan => (vec![cuboid([0.0; 3], [0.0485, 0.025, 0.041], [60, 90, 170])], [240, 220, 60]),
        C::TomatoSoupCan => (vec![cylinder_z([0.0; 3], 0.033, 0.0505, [200, 40, 40])], [240, 240, 240]),
        C::TunaFishCan => (vec![cylinder_z([0.0; 3], 0.0425, 0.0165, [180, 180, 190])], [60, 90, 170]),
        C::MustardBottle => (
            vec![
                // Body 0.085 x 0.050, shoulder tapering to the nozzle, off-centre cap on top.
                bottle_body((0.0425, 0.025, 0.015), 0.13, (0.022, 0.016, 0.152, 0.008), [230, 190, 20]),
                cylinder_z([0.012, 0.0, 0.1635], 0.011, 0.0115, [220, 175, 15]),
            ],
            [190, 40, 30],
        ),
        C::BleachCleanser => (
            vec![
                // Body 0.098 x 0.065, shoulder to 0.22 m, cap offset toward -x.
                bottle_body((0.049, 0.0325, 0.015), 0.185, (0.030, 0.022, 0.22, -0.015), [240, 240, 235]),
                cylinder_z([-0.02, 0.0, 0.235], 0.014, 0.015, [230, 120, 40]),
            ],
            [60, 120, 220],
        ),
        C::PitcherBase => (
            vec![
                cylinder_z([0.0, 0.0, 0.0], 0.054, 0.1175, [40, 90, 200]),
                // Handle on +x: a grip and two struts joining it to the body.
                cuboid([0.078, 0.0, 0.0], [0.007, 0.012, 0.060], [35, 80, 185]),
                cuboid([0.064, 0.0, 0.053], [0.016, 0.012, 0.007], [35, 80, 185]),
                cuboid([0.064, 0.0, -0.053], [0.016, 0.012, 0.007], [35, 80, 185]),
            ],
            [220, 220, 240],
        ),
        C::PowerDrill => {
            let mut battery = cuboid([-0.037, 0.0, -0.070], [0.055, 0.035, 0.025], [30, 30, 30]);
            battery.labelled = false;
            let mut chuck = cylinder_x([0.080, 0.0, 0.068], 0.012, 0.012, [60, 60, 60]);
            chuck.labelled = false;
            (
                vec![
                    battery,
                    cuboid([-0.035, 0.0, 0.0], [0.020, 0.020, 0.045], [30, 150, 140]),
                    cylinder_x([0.0, 0.0, 0.068], 0.027, 0.070, [30, 150, 140]),
                    chuck,
                ],
                [240, 200, 40],
            )
        }
    };
    ObjectModel::from_parts(class, parts, label, "builtin".to_string())
}

/// The models of all twelve objects.
#[derive(Clone)]
pub struct Catalogue {
    models: BTreeMap<ObjectClass, ObjectModel>,
}

impl Catalogue {
    /// The built-in compound convex models.
    pub fn builtin() -> Self {
        Self { models: ObjectClass::ALL.into_iter().map(|c| (c, builtin_model(c))).collect() }
    }

    /// The built-in models, with every object that has `<dir>/<id>/textured_simple.obj` replaced
    /// by its mesh, decomposed into convex parts with V-HACD. The mesh is taken in its own frame
    /// (re-centred on its bounding box); the label face is wherever -y points in that frame.
    pub fn with_ycb_dir(dir: &Path) -> Result<Self, WorldError> {
        std::fs::read_dir(dir).map_err(|source| WorldError::YcbDir { path: dir.to_path_buf(), source })?;
        let mut catalogue = Self::builtin();
        let mut loaded = 0;
        for class in ObjectClass::ALL {
            let path = dir.join(class.ycb_id()).join("textured_simple.obj");
            if !path.is_file() {
                continue;
            }
            let model = mesh_model(class, &path)?;
            catalogue.models.insert(class, model);
            loaded += 1;
        }
        if loaded == 0 {
            return Err(WorldError::YcbDirEmpty {
                path: dir.to_path_buf(),
                known: ObjectClass::known_list(),
            });
        }
        Ok(catalogue)
    }

    /// The model of `class`.
    pub fn model(&self, class: ObjectClass) -> &ObjectModel {
        // Both constructors fill every class.
        &self.models[&class]
    }

    /// All models in YCB id order.
    pub fn models(&self) -> impl Iterator<Item = &ObjectModel> {
        self.models.values()
    }
}

fn mesh_model(class: ObjectClass, path: &Path) -> Result<ObjectModel, WorldError> {
    let mesh_err = |source| WorldError::Mesh { class, source };
    let data = mesh::load_obj(path).map_err(mesh_err)?;
    let hulls = mesh::convex_decomposition(&data).map_err(mesh_err)?;
    let builtin = builtin_model(class);
    let colour = builtin.parts[0].colour;
    let parts =
        hulls.into_iter().map(|shape| Part { shape, pose: Pose::IDENTITY, colour, labelled: true }).collect();
    Ok(ObjectModel::from_parts(class, parts, builtin.label_colour, path.display().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_in_every_form() {
        for c in ObjectClass::ALL {
            assert_eq!(c.ycb_id().parse::<ObjectClass>().unwrap(), c);
            assert_eq!(c.spoken_name().parse::<ObjectClass>().unwrap(), c);
            assert_eq!(c.ycb_id()[4..].parse::<ObjectClass>().unwrap(), c);
            let names = c.spoken_names();
            assert_eq!(names[0], c.spoken_name());
            assert!(names.len() <= crate::instruction::MAX_NAMES, "{c:?}");
        }
        let err = "banana".parse::<ObjectClass>().unwrap_err().to_string();
        assert!(err.contains("\"banana\"") && err.contains("003_cracker_box"), "{err}");
    }

    #[test]
    fn models_have_the_catalogue_sizes() {
        let cat = Catalogue::builtin();
        // (class, expected full extents x, y, z) within 1 cm.
        let table = [
            (ObjectClass::CrackerBox, [0.158, 0.060, 0.210]),
            (ObjectClass::SugarBox, [0.089, 0.038, 0.175]),
            (ObjectClass::MustardBottle, [0.085, 0.050, 0.175]),
            (ObjectClass::PitcherBase, [0.139, 0.108, 0.235]),
            (ObjectClass::BleachCleanser, [0.098, 0.065, 0.250]),
            (ObjectClass::PowerDrill, [0.184, 0.070, 0.190]),
            (ObjectClass::TomatoSoupCan, [0.066, 0.066, 0.101]),
        ];
        for (class, size) in table {
            let m = cat.model(class);
            let e = m.local_aabb.extents();
            for k in 0..3 {
                assert!((e[k] - size[k]).abs() < 0.01, "{class} axis {k}: {} vs {}", e[k], size[k]);
            }
            // Origin at the bounding-box centre.
            assert!(m.local_aabb.center().length() < 1e-5, "{class}");
        }
    }

    #[test]
    fn densities_give_catalogue_masses() {
        let cat = Catalogue::builtin();
        for m in cat.models() {
            let mass: f32 = m.parts.iter().map(|p| p.shape.mass_properties(m.density()).mass()).sum();
            assert!((mass - m.class.mass()).abs() < 1e-4, "{}", m.class);
            assert!(m.density() > 50.0 && m.density() < 3000.0, "{} density {}", m.class, m.density());
        }
    }

    #[test]
    fn asymmetric_objects_keep_their_features() {
        let cat = Catalogue::builtin();
        // The pitcher's handle sticks out on +x; the drill's battery is wider than its handle.
        let pitcher = cat.model(ObjectClass::PitcherBase);
        assert_eq!(pitcher.parts.len(), 4);
        assert!(pitcher.local_aabb.maxs.x - pitcher.parts[0].pose.translation.x > 0.08);
        let drill = cat.model(ObjectClass::PowerDrill);
        assert_eq!(drill.parts.len(), 4);
        // Bottles carry a cap above the body.
        let bleach = cat.model(ObjectClass::BleachCleanser);
        assert!(
            bleach.parts[1].pose.translation.z
                > bleach.parts[0].shape.compute_aabb(&bleach.parts[0].pose).maxs.z - 0.02
        );
    }
}
