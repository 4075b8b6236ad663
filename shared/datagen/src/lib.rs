//! Training-data generation: one shard of scenes, each scene's first task observed and its
//! reorientation candidates labelled ([`simworld::label`]), written as a [`dataset`] shard.
//!
//! Main items: [`DatasetSpec`] (scene count, seed base, what to label per scene) and
//! [`generate_shard`]; [`finished_shard`] tells a resumed run which shards are done.
//!
//! Shard `k` of a data set with seed base `B` holds the scenes with seeds
//! `B + k * SHARD_SCENES .. B + (k + 1) * SHARD_SCENES` (cut at the data set's end), so any
//! machine can generate any shard, and a shard's bytes depend only on its seeds.
//!
//! Arrays, per scene (`S`): `scene_seed` u64, `task_index` i32, `target_class` i32 (index into
//! the sidecar's `classes`), `level` i32 (0 bottom .. 2 top), `face` i32 (0 front, 1 back,
//! 2 left, 3 right), `reference` i32 (0 name, 1 heaviest, 2 lightest), `template` i32,
//! `object_pose` f32 [S, 7], `placement` f32 [S, 7], `rgb` u8 [S, 240, 320, 3], `depth` f32
//! [S, 240, 320] (z-depth, m), `mask` u8 [S, 240, 320], `heightmap` f32 [S, 128, 128] (m above
//! the table, NaN unobserved), `intrinsics` f32 [S, 4] (fx, fy, cx, cy), `camera_pose` f32
//! [S, 7] (the camera the robot assumes: in the realistic world the frame was taken from
//! where it really was, a little off). Per candidate (`C`): `cand_scene` i32 (row in the scene arrays), `cand_pose` f32
//! [C, 7], `cand_pick` f32 [C, 6] and `cand_place` f32 [C, 6] (object-frame point and normal),
//! `cand_settled` f32 [C, 7], `m1` u8, `m2` u8, `executed` u8, `exec_m1` u8, `exec_m2` u8, and
//! ReorientBot's labels of the same candidates ([`simworld::label::ReorientBotLabel`]):
//! `rb_pickable` u8, `rb_graspable` u8, `rb_placable` u8, `rb_reorientable` u8, `rb_length` f32
//! (joint-space length of the carry, rad; NaN where not reorientable).
//! Poses are `x, y, z, qx, qy, qz, qw`.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use dataset::{Array, DATASET_VERSION, NpzWriter, ShardMeta, read_npz, shard_file_stem};
use math::pose_to_array;
use scene::Scene;
use simworld::label::{LabelParams, SceneLabels, label_scene};
use world::{Catalogue, ObjectClass};

/// Scenes per shard.
pub const SHARD_SCENES: usize = 16;

/// Everything that can stop a shard.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatagenError {
    /// Scene generation or labelling failed.
    #[error("scene {seed}: {source}")]
    Scene {
        /// Scene seed.
        seed: u64,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Writing or reading a shard failed.
    #[error(transparent)]
    Dataset(#[from] dataset::DatasetError),
}

/// A data set's layout.
#[derive(Clone, Copy, Debug)]
pub struct DatasetSpec {
    /// Total scenes.
    pub scenes: usize,
    /// Seed of scene 0.
    pub seed_base: u64,
    /// What to label per scene.
    pub label: LabelParams,
}

impl DatasetSpec {
    /// Number of shards.
    pub fn shard_count(&self) -> usize {
        self.scenes.div_ceil(SHARD_SCENES)
    }

    /// Seeds `[first, end)` of shard `k`.
    pub fn seeds(&self, k: usize) -> [u64; 2] {
        let first = k * SHARD_SCENES;
        let end = ((k + 1) * SHARD_SCENES).min(self.scenes);
        [self.seed_base + first as u64, self.seed_base + end as u64]
    }
}

/// Paths of shard `k` in `dir`: (npz, sidecar).
pub fn shard_paths(dir: &Path, k: usize) -> (PathBuf, PathBuf) {
    let stem = shard_file_stem(k);
    (dir.join(format!("{stem}.npz")), dir.join(format!("{stem}.json")))
}

/// The finished shard `k`, if its sidecar and archive are both complete and of this version.
pub fn finished_shard(dir: &Path, k: usize, spec: &DatasetSpec) -> Result<Option<ShardMeta>, DatagenError> {
    let (npz, json) = shard_paths(dir, k);
    if !json.exists() || !npz.exists() {
        return Ok(None);
    }
    let meta = ShardMeta::read(&json)?;
    if meta.seeds != spec.seeds(k) {
        return Ok(None);
    }
    if meta.world != spec.label.realism.name() {
        return Err(DatagenError::Dataset(dataset::DatasetError::Corrupt {
            path: json,
            message: format!(
                "is a shard of the {} world; this data set is of the {} world (use another directory)",
                meta.world, spec.label.realism
            ),
        }));
    }
    let arrays = read_npz(&npz)?;
    let scenes = arrays.get("scene_seed").map(|a| a.len());
    let cands = arrays.get("m1").map(|a| a.len());
    if scenes != Some(meta.scenes) || cands != Some(meta.candidates) {
        return Err(DatagenError::Dataset(dataset::DatasetError::Corrupt {
            path: npz,
            message: format!(
                "holds {scenes:?} scenes and {cands:?} candidates, its sidecar says {} and {}",
                meta.scenes, meta.candidates
            ),
        }));
    }
    Ok(Some(meta))
}

/// Generates and writes shard `k`; `on_scene` is called after every scene.
pub fn generate_shard(
    catalogue: &Catalogue,
    dir: &Path,
    k: usize,
    spec: &DatasetSpec,
    on_scene: &(dyn Fn() + Sync),
) -> Result<ShardMeta, DatagenError> {
    let [first, end] = spec.seeds(k);
    let mut rows = Vec::new();
    for seed in first..end {
        let err = |e: Box<dyn std::error::Error + Send + Sync>| DatagenError::Scene { seed, source: e };
        let scene = Scene::generate(catalogue, seed).map_err(|e| err(Box::new(e)))?;
        let labels = label_scene(catalogue, &scene, 0, &spec.label).map_err(|e| err(Box::new(e)))?;
        rows.push((scene, labels));
        on_scene();
    }
    let (npz, json) = shard_paths(dir, k);
    let mut meta = write_arrays(&npz, &rows, spec.label.realism)?;
    meta.shard = k;
    meta.seeds = [first, end];
    meta.write(&json)?;
    Ok(meta)
}

fn write_arrays(
    path: &Path,
    rows: &[(Scene, SceneLabels)],
    realism: world::Realism,
) -> Result<ShardMeta, DatagenError> {
    let s = rows.len();
    let mut w = NpzWriter::create(path)?;
    let per_scene_i32 =
        |f: &dyn Fn(&Scene) -> i32| Array::i32(vec![s], rows.iter().map(|(sc, _)| f(sc)).collect());
    w.add("scene_seed", &Array::u64(vec![s], rows.iter().map(|(sc, _)| sc.seed).collect()))?;
    w.add("task_index", &Array::i32(vec![s], rows.iter().map(|(_, l)| l.task_index as i32).collect()))?;
    w.add("target_class", &per_scene_i32(&|sc| sc.tasks[0].target_class.index() as i32))?;
    w.add("level", &per_scene_i32(&|sc| sc.tasks[0].level as i32))?;
    w.add("face", &per_scene_i32(&|sc| sc.tasks[0].face as i32))?;
    w.add("reference", &per_scene_i32(&|sc| sc.tasks[0].reference as i32))?;
    w.add("template", &per_scene_i32(&|sc| sc.tasks[0].wording.template as i32))?;
    w.add(
        "object_pose",
        &Array::f32(vec![s, 7], rows.iter().flat_map(|(_, l)| pose_to_array(&l.object_pose)).collect()),
    )?;
    w.add(
        "placement",
        &Array::f32(
            vec![s, 7],
            rows.iter().flat_map(|(sc, _)| pose_to_array(&sc.tasks[0].placement)).collect(),
        ),
    )?;
    let (h, wd) = rows
        .first()
        .map(|(_, l)| (l.frame.camera.intrinsics.height as usize, l.frame.camera.intrinsics.width as usize))
        .unwrap_or((0, 0));
    w.add(
        "rgb",
        &Array::u8(vec![s, h, wd, 3], rows.iter().flat_map(|(_, l)| l.frame.rgb.iter().copied()).collect()),
    )?;
    w.add(
        "depth",
        &Array::f32(vec![s, h, wd], rows.iter().flat_map(|(_, l)| l.frame.depth.iter().copied()).collect()),
    )?;
    w.add(
        "mask",
        &Array::u8(vec![s, h, wd], rows.iter().flat_map(|(_, l)| l.mask.iter().map(|&m| m as u8)).collect()),
    )?;
    let (gr, gc) =
        rows.first().map(|(_, l)| (l.heightmap.grid.rows, l.heightmap.grid.cols)).unwrap_or((0, 0));
    w.add(
        "heightmap",
        &Array::f32(
            vec![s, gr, gc],
            rows.iter().flat_map(|(_, l)| l.heightmap.heights.iter().copied()).collect(),
        ),
    )?;
    w.add(
        "intrinsics",
        &Array::f32(
            vec![s, 4],
            rows.iter()
                .flat_map(|(_, l)| {
                    let k = l.frame.camera.intrinsics;
                    [k.fx, k.fy, k.cx, k.cy]
                })
                .collect(),
        ),
    )?;
    w.add(
        "camera_pose",
        &Array::f32(
            vec![s, 7],
            rows.iter().flat_map(|(_, l)| pose_to_array(&l.frame.camera.camera_to_world)).collect(),
        ),
    )?;

    let cands: Vec<(usize, &simworld::label::CandidateLabel)> =
        rows.iter().enumerate().flat_map(|(i, (_, l))| l.candidates.iter().map(move |c| (i, c))).collect();
    let c = cands.len();
    w.add("cand_scene", &Array::i32(vec![c], cands.iter().map(|(i, _)| *i as i32).collect()))?;
    w.add(
        "cand_pose",
        &Array::f32(vec![c, 7], cands.iter().flat_map(|(_, x)| pose_to_array(&x.pose)).collect()),
    )?;
    w.add("cand_pick", &Array::f32(vec![c, 6], cands.iter().flat_map(|(_, x)| x.pick.to_array()).collect()))?;
    w.add(
        "cand_place",
        &Array::f32(vec![c, 6], cands.iter().flat_map(|(_, x)| x.place.to_array()).collect()),
    )?;
    w.add(
        "cand_settled",
        &Array::f32(vec![c, 7], cands.iter().flat_map(|(_, x)| pose_to_array(&x.settled)).collect()),
    )?;
    let flag = |f: &dyn Fn(&simworld::label::CandidateLabel) -> bool| {
        Array::u8(vec![c], cands.iter().map(|(_, x)| f(x) as u8).collect())
    };
    w.add("m1", &flag(&|x| x.m1))?;
    w.add("m2", &flag(&|x| x.m2))?;
    w.add("executed", &flag(&|x| x.executed.is_some()))?;
    w.add("exec_m1", &flag(&|x| x.executed.is_some_and(|e| e.m1)))?;
    w.add("exec_m2", &flag(&|x| x.executed.is_some_and(|e| e.m2)))?;
    w.add("rb_pickable", &flag(&|x| x.reorientbot.pickable))?;
    w.add("rb_graspable", &flag(&|x| x.reorientbot.graspable))?;
    w.add("rb_placable", &flag(&|x| x.reorientbot.placable))?;
    w.add("rb_reorientable", &flag(&|x| x.reorientbot.reorientable))?;
    w.add(
        "rb_length",
        &Array::f32(vec![c], cands.iter().map(|(_, x)| x.reorientbot.length.unwrap_or(f32::NAN)).collect()),
    )?;
    w.finish()?;

    let executed: Vec<_> = cands.iter().filter_map(|(_, x)| x.executed.map(|e| (x, e))).collect();
    let compared: Vec<_> = executed.iter().filter(|(_, e)| e.m1).collect();
    Ok(ShardMeta {
        version: DATASET_VERSION,
        shard: 0,
        seeds: [0, 0],
        scenes: s,
        candidates: c,
        m1_positive: cands.iter().filter(|(_, x)| x.m1).count(),
        m2_positive: cands.iter().filter(|(_, x)| x.m2).count(),
        executed: executed.len(),
        m1_agree: executed.iter().filter(|(x, e)| x.m1 == e.m1).count(),
        m2_agree: compared.iter().filter(|(x, e)| x.m2 == e.m2).count(),
        m2_compared: compared.len(),
        rb_pickable: cands.iter().filter(|(_, x)| x.reorientbot.pickable).count(),
        rb_reorientable: cands.iter().filter(|(_, x)| x.reorientbot.reorientable).count(),
        prompts: rows.iter().map(|(sc, _)| sc.tasks[0].prompt.clone()).collect(),
        held_out_templates: world::instruction::held_out_templates(),
        classes: ObjectClass::ALL.iter().map(|c| c.ycb_id().to_string()).collect(),
        world: realism.name().to_string(),
    })
}
