//! Rust against Python on the committed models: the fixtures in `models/fixtures/` hold inputs
//! and the outputs of the Python side (`reorient-train manifest` / `sampler` write them).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dataset::Array;
use models::sampler::{Noise, Request, SamplerConfig, SamplerModels, sample};
use models::{Feasibility, FeasibilityInput, Input, Manifest, SceneTask, ScoreModel, Signature, TextEncoder};

fn models_dir() -> PathBuf {
    models::env_models_dir()
}

fn manifest() -> Manifest {
    Manifest::load(&models_dir()).expect("models/manifest.toml loads")
}

fn npz(name: &str) -> BTreeMap<String, Array> {
    dataset::read_npz(&models_dir().join("fixtures").join(name)).expect("fixture reads")
}

fn f32s(a: &BTreeMap<String, Array>, key: &str) -> Vec<f32> {
    a.get(key).and_then(|v| v.as_f32()).unwrap_or_else(|| panic!("fixture array {key} (f32)"))
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot = |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f32>();
    dot(a, b) / (dot(a, a) * dot(b, b)).sqrt()
}

/// The fixtures were written by ONNX Runtime on the export machine. Its int8 kernels differ by
/// CPU (the text encoder's weights are int8): on an AVX2 machine without AVX-512 the text
/// embeddings differ from the fixture's by up to 3.9e-3 (cosine 0.99974), in Python's ONNX
/// Runtime as in ours, and the sampler's steps, which take M1's and M2's gradients, by 1e-4.
/// The float kernels differ too, in the order they sum: on an AVX-512 machine the sampler's
/// steps differ from the current fixture's by up to 2.6e-3 and M2 at the final poses by 5.8e-3,
/// 5.8e-4 of it there after the first step, which divides eps by
/// sqrt(abar_T) ~ 2.4e-4, so a rounding of 1e-7 in the network's eps is 4e-4 in x; a wrong
/// schedule, weight or guidance term moves the poses by tenths.
/// The Rust side matches Python's on one machine; these bounds cover the machines seen.
const TEXT_MAX_DIFF: f32 = 1e-2;
const TEXT_MIN_COSINE: f32 = 0.999;
const SAMPLER_MAX_DIFF: f32 = 1e-2;

#[test]
fn text_embeddings_match_python() {
    let m = manifest();
    let mut enc = TextEncoder::open(&m, 1).expect("text encoder opens");
    let path = models_dir().join("fixtures/text_encoder.json");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json");
    let sentences = doc["sentences"].as_array().expect("sentences");
    assert!(sentences.len() >= 3);
    let want_all: Vec<Vec<f32>> = (0..sentences.len())
        .map(|i| {
            doc["embeddings"][i]
                .as_array()
                .expect("row")
                .iter()
                .map(|v| v.as_f64().expect("f") as f32)
                .collect()
        })
        .collect();
    for (i, s) in sentences.iter().enumerate() {
        let s = s.as_str().expect("string");
        let ids: Vec<i64> =
            doc["ids"][i].as_array().expect("ids").iter().map(|v| v.as_i64().expect("id")).collect();
        assert_eq!(enc.tokenize(s).expect("tokenizes"), ids, "token ids of {s:?}");
        let got = enc.embed(s).expect("embeds");
        let (d, cos) = (max_abs_diff(&got, &want_all[i]), cosine(&got, &want_all[i]));
        assert!(
            d < TEXT_MAX_DIFF && cos > TEXT_MIN_COSINE,
            "embedding of {s:?} differs by {d} (cosine {cos})"
        );
        // Closer to its own sentence's embedding than to any other's, by far.
        for (j, other) in want_all.iter().enumerate().filter(|&(j, _)| j != i) {
            let c = cosine(&got, other);
            assert!(c < cos - 0.01, "embedding of {s:?}: cosine {c} to sentence {j}'s, {cos} to its own");
        }
    }
    let texts: Vec<&str> = sentences.iter().map(|s| s.as_str().expect("string")).collect();
    let each = enc.embed_each(&texts).expect("embeds each");
    assert_eq!(each.len(), texts.len());
    assert!(enc.embed_each::<&str>(&[]).expect("none").is_empty());
}

/// The encoder memoizes embeddings, which is exact only because a sentence is always encoded
/// alone: what the memo gives equals, bit for bit, what a fresh encoder gives, whatever came
/// before it.
#[test]
fn the_memo_gives_what_a_fresh_encoder_does_whatever_came_before() {
    let m = manifest();
    let spans = [
        "middle shelf",
        "top shelf",
        "face left",
        "sugar box",
        "the mustard bottle",
        "upright",
        "reorient the sugar box to face right and place it on the middle shelf",
        "top shelf",
    ];
    let mut used = TextEncoder::open(&m, 1).expect("text encoder opens");
    let first = used.embed_each(&spans).expect("embeds");
    for (s, got) in spans.iter().zip(&first).rev() {
        let mut fresh = TextEncoder::open(&m, 1).expect("text encoder opens");
        assert_eq!(got, &fresh.embed(s).expect("embeds"), "{s:?} after others and alone");
        assert_eq!(got, &used.embed(s).expect("embeds"), "{s:?} from the memo");
    }
}

#[test]
fn scene_task_outputs_match_python() {
    let m = manifest();
    let mut st = SceneTask::open(&m, 1).expect("scene-task opens");
    let fx = npz("scene_task.npz");
    let rgb = fx["rgb"].data.clone();
    let out = st.run(&rgb, &f32s(&fx, "depth"), &f32s(&fx, "embedding")).expect("runs");
    for (name, got) in [
        ("phi", &out.phi),
        ("mask_logits", &out.mask_logits),
        ("class_logits", &out.class_logits),
        ("level_logits", &out.level_logits),
        ("face_logits", &out.face_logits),
    ] {
        let d = max_abs_diff(got, &f32s(&fx, name));
        assert!(d < 1e-4, "{name} differs from Python by {d}");
    }
}

fn rows<const N: usize>(v: &[f32]) -> Vec<[f32; N]> {
    v.chunks_exact(N).map(|c| std::array::from_fn(|j| c[j])).collect()
}

#[test]
fn sampler_matches_the_python_reference_on_fixed_noise() {
    let m = manifest();
    let mut diffusion = ScoreModel::open(&m, 1).expect("diffusion opens");
    let mut m1 = Feasibility::open(&m, "m1", 1).expect("m1 opens");
    let mut m2 = Feasibility::open(&m, "m2", 1).expect("m2 opens");
    let fx = npz("sampler.npz");
    let c = f32s(&fx, "config");
    let cfg = SamplerConfig {
        steps: c[0] as usize,
        samples: c[1] as usize,
        keep: c[2] as usize,
        w_c: f64::from(c[3]),
        w1: f64::from(c[4]),
        w2: f64::from(c[5]),
        sigma_g: f64::from(c[6]),
        guidance: c[7] > 0.5,
    };
    let heightmap = f32s(&fx, "heightmap");
    let class_index = fx["class_index"].data[0] as usize;
    let object_pose: [f32; 7] = rows::<7>(&f32s(&fx, "object_pose"))[0];
    let in1 = FeasibilityInput { feature: m1.encode(&heightmap).expect("encodes"), class_index, object_pose };
    let in2 = FeasibilityInput { feature: m2.encode(&heightmap).expect("encodes"), class_index, object_pose };
    let to64 = |v: Vec<[f32; 7]>| v.into_iter().map(|r| r.map(f64::from)).collect::<Vec<_>>();
    let x_init = to64(rows::<7>(&f32s(&fx, "x_init")));
    let z_all = to64(rows::<7>(&f32s(&fx, "z")));
    let noise = Noise { x_init, z: z_all.chunks(cfg.samples).map(|c| c.to_vec()).collect() };
    let eta1 = rows::<6>(&f32s(&fx, "eta1"));
    let eta2 = rows::<6>(&f32s(&fx, "eta2"));
    let phi = f32s(&fx, "phi");
    let req = Request { phi: &phi, m1: &in1, m2: &in2, eta1: &eta1, eta2: &eta2 };
    let mut sm = SamplerModels { diffusion: &mut diffusion, m1: &mut m1, m2: &mut m2 };
    let got = sample(&mut sm, &req, &cfg, &noise).expect("samples");
    let want_steps = f32s(&fx, "x_steps");
    let got_steps: Vec<f32> = got.trace.iter().flatten().flatten().map(|&v| v as f32).collect();
    let d_steps = max_abs_diff(&got_steps, &want_steps);
    let got_poses: Vec<f32> = got.poses.iter().flatten().copied().collect();
    let d_poses = max_abs_diff(&got_poses, &f32s(&fx, "poses"));
    assert!(
        d_steps < SAMPLER_MAX_DIFF && d_poses < SAMPLER_MAX_DIFF,
        "x per step differs by {d_steps}, poses by {d_poses}"
    );
    let (d1, d2) = (max_abs_diff(&got.m1, &f32s(&fx, "m1")), max_abs_diff(&got.m2, &f32s(&fx, "m2")));
    assert!(d1 < SAMPLER_MAX_DIFF && d2 < SAMPLER_MAX_DIFF, "M1 differs by {d1}, M2 by {d2}");
    let order: Vec<usize> = fx["order"]
        .data
        .chunks_exact(4)
        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .collect();
    // The ranking by M1 x M2 is the fixture's, except that two poses whose fixture products
    // are within the kernels' difference may trade places.
    let (fm1, fm2) = (f32s(&fx, "m1"), f32s(&fx, "m2"));
    let product = |i: usize| fm1[i] * fm2[i];
    assert_eq!(got.order.len(), order.len());
    for (k, (&a, &b)) in got.order.iter().zip(&order).enumerate() {
        assert!(
            (product(a) - product(b)).abs() < 2.0 * SAMPLER_MAX_DIFF,
            "rank {k}: pose {a} where the fixture has {b} (products {} and {})",
            product(a),
            product(b)
        );
    }
    // same noise, same samples, bit for bit
    let again = sample(&mut sm, &req, &cfg, &noise).expect("samples");
    assert_eq!(again.poses, got.poses);
}

#[test]
fn wrong_input_shape_is_an_error_naming_the_file() {
    let m = manifest();
    let mut f = Feasibility::open(&m, "m1", 1).expect("opens");
    let err = f.encode(&[0.0; 100]).expect_err("wrong size").to_string();
    assert!(err.contains("heightmap of 100 cells"), "{err}");
    let sig = Signature { inputs: &[("heightmap", &[1, 1, 128, 128])], outputs: &[("feature", &[1, 64])] };
    let mut g = models::Graph::open(&m, "m1_encoder", &sig, 1).expect("opens");
    let err = g.run(&[Input::F32(vec![1, 1, 64, 64], &[0.0; 64 * 64])]).expect_err("shape").to_string();
    assert!(err.contains("m1_encoder.onnx") && err.contains("[1, 1, 64, 64]"), "{err}");
}

/// A copy of the manifest directory's `m1_encoder` with the manifest edited by `edit`.
fn edited_copy(tag: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let src = models_dir();
    let dir = std::env::temp_dir().join(format!("reorient-models-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    for f in ["m1_encoder.onnx", "m1.json"] {
        std::fs::copy(src.join(f), dir.join(f)).expect("copy");
    }
    let text = std::fs::read_to_string(src.join("manifest.toml")).expect("manifest");
    std::fs::write(dir.join("manifest.toml"), edit(&text)).expect("write");
    dir
}

fn open_encoder(dir: &Path) -> Result<models::Graph, models::ModelError> {
    let m = Manifest::load(dir)?;
    let sig = Signature { inputs: &[("heightmap", &[1, 1, 128, 128])], outputs: &[("feature", &[1, 64])] };
    models::Graph::open(&m, "m1_encoder", &sig, 1)
}

#[test]
fn missing_file_hash_mismatch_and_signature_mismatch_are_clear_errors() {
    // missing: scene_task.onnx is listed but not copied
    let dir = edited_copy("missing", |t| t.to_string());
    let m = Manifest::load(&dir).expect("loads");
    let err = SceneTask::open(&m, 1).err().expect("missing file").to_string();
    assert!(err.contains("scene_task.onnx: missing"), "{err}");
    // a changed byte
    let path = dir.join("m1_encoder.onnx");
    let mut bytes = std::fs::read(&path).expect("read");
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&path, bytes).expect("write");
    let err = open_encoder(&dir).err().expect("hash").to_string();
    assert!(err.contains("m1_encoder.onnx") && err.contains("does not match"), "{err}");
    std::fs::remove_dir_all(&dir).ok();

    // the manifest says another shape than the code feeds
    let dir = edited_copy("shape", |t| {
        let at = t.find("name = \"m1_encoder\"").expect("entry");
        let (head, tail) = t.split_at(at);
        format!("{head}{}", tail.replacen("shape = [1, 1, 128, 128]", "shape = [1, 1, 64, 64]", 1))
    });
    let err = open_encoder(&dir).err().expect("signature").to_string();
    assert!(
        err.contains("m1_encoder.onnx") && err.contains("heightmap") && err.contains("[1, 1, 64, 64]"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A warm-up's embeddings, made by another encoder on another thread, are the ones this
/// encoder makes itself.
#[test]
fn a_warm_up_gives_what_the_encoder_itself_does() {
    let m = manifest();
    let sentences = vec![
        "reorient the sugar box to face left and place it on the top shelf".to_string(),
        "upright".into(),
    ];
    let mut warmed = TextEncoder::open(&m, 1).expect("text encoder opens");
    let mut warming = Some(warmed.warm_up(&m, 1, sentences.clone()));
    while let Some(w) = warming.take() {
        warming = warmed.take_warm(w);
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let mut fresh = TextEncoder::open(&m, 1).expect("text encoder opens");
    for s in &sentences {
        assert_eq!(warmed.embed(s).expect("embeds"), fresh.embed(s).expect("embeds"), "{s:?}");
    }
}

/// With the warm-up's encoder kept as its twin, `embed_each` encodes the sentences it has not
/// seen on two threads; each embedding is still the one the sentence gets alone, in the order
/// asked.
#[test]
fn an_encoder_sharing_new_sentences_with_its_twin_gives_each_its_own_embedding() {
    let m = manifest();
    let mut shared = TextEncoder::open(&m, 1).expect("text encoder opens");
    let warming = shared.warm_up(&m, 1, vec!["upright".to_string()]);
    shared.finish_warm(warming);
    assert!(shared.has_twin());
    let spans =
        ["middle shelf", "top shelf", "face left", "upright", "sugar box", "the mustard bottle", "top shelf"];
    let got = shared.embed_each(&spans).expect("embeds");
    let mut fresh = TextEncoder::open(&m, 1).expect("text encoder opens");
    for (s, e) in spans.iter().zip(&got) {
        assert_eq!(e, &fresh.embed(s).expect("embeds"), "{s:?}");
    }
    // Seen now: the memo answers, the same, and the twin stays for the next new sentences.
    assert_eq!(shared.embed_each(&spans).expect("embeds"), got);
    assert!(shared.has_twin(), "the twin was dropped by a call with nothing new to share");
    let more = ["bottom shelf", "face front", "top shelf"];
    let got = shared.embed_each(&more).expect("embeds");
    assert!(shared.has_twin());
    for (s, e) in more.iter().zip(&got) {
        assert_eq!(e, &fresh.embed(s).expect("embeds"), "{s:?}");
    }
}
