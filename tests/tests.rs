//! End-to-end tests of the `reorient` command-line tool.

mod cli {
    use std::path::Path;
    use std::process::{Command, Output};

    fn reorient(args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_reorient")).args(args).output().expect("run reorient")
    }

    fn stderr(out: &Output) -> String {
        String::from_utf8_lossy(&out.stderr).into_owned()
    }

    fn render(seed: &str, task: &str, out: &Path) -> Vec<u8> {
        let o = reorient(&["render", "--seed", seed, "--task-index", task, "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    }

    #[test]
    fn render_same_seed_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let a = render("5", "1", &dir.path().join("a.png"));
        let b = render("5", "1", &dir.path().join("b.png"));
        assert_eq!(a, b);
        assert_eq!(&a[1..4], b"PNG");
        // Another task of the same scene draws another panel.
        let c = render("5", "0", &dir.path().join("c.png"));
        assert_ne!(a, c);
    }

    #[test]
    fn scene_json_has_the_documented_shape() {
        let o = reorient(&["scene", "--seed", "9", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["seed"], 9);
        let objects = v["objects"].as_array().unwrap();
        assert!(objects.len() >= 4 && objects.len() <= 8);
        for o in objects {
            assert!(o["class"].as_str().unwrap().len() > 4);
            assert_eq!(o["position"].as_array().unwrap().len(), 3);
            let q: Vec<f64> =
                o["quaternion"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-4);
        }
        let tasks = v["tasks"].as_array().unwrap();
        assert!(!tasks.is_empty());
        for t in tasks {
            let i = t["target_index"].as_u64().unwrap() as usize;
            assert_eq!(objects[i]["class"], t["target_class"]);
            assert!(["bottom", "middle", "top"].contains(&t["level"].as_str().unwrap()));
            assert!(["front", "back", "left", "right"].contains(&t["face"].as_str().unwrap()));
            assert!(t["prompt"].as_str().unwrap().contains(t["level"].as_str().unwrap()));
            assert_eq!(t["placement"]["position"].as_array().unwrap().len(), 3);
            assert_eq!(t["placement"]["quaternion"].as_array().unwrap().len(), 4);
        }
        let again = reorient(&["scene", "--seed", "9", "--json"]);
        assert_eq!(o.stdout, again.stdout);
    }

    #[test]
    fn scene_summary_lists_objects_and_tasks() {
        let o = reorient(&["scene", "--seed", "9"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8(o.stdout).unwrap();
        assert!(text.starts_with("scene 9 "), "{text}");
        assert!(text.contains("object 0: ") && text.contains("task 0: \""), "{text}");
    }

    #[test]
    fn out_of_range_task_index_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.png");
        let o = reorient(&["render", "--seed", "5", "--task-index", "99", "--out", out.to_str().unwrap()]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(e.contains("task index 99 is out of range") && e.contains("scene 5 has 4 tasks"), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        assert!(!out.exists());
    }

    #[test]
    fn ycb_dir_errors_name_the_problem() {
        let o = reorient(&["scene", "--seed", "1", "--ycb-dir", "/nonexistent/ycb"]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains("cannot read the YCB directory /nonexistent/ycb"), "{}", stderr(&o));

        let dir = tempfile::tempdir().unwrap();
        let mesh_dir = dir.path().join("021_bleach_cleanser");
        std::fs::create_dir(&mesh_dir).unwrap();
        std::fs::write(mesh_dir.join("textured_simple.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n").unwrap();
        let o = reorient(&["scene", "--seed", "1", "--ycb-dir", dir.path().to_str().unwrap()]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(
            e.contains("021_bleach_cleanser") && e.contains("textured_simple.obj:4") && e.contains("7"),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }

    #[test]
    fn ycb_meshes_render() {
        let dir = tempfile::tempdir().unwrap();
        let mesh_dir = dir.path().join("003_cracker_box");
        std::fs::create_dir(&mesh_dir).unwrap();
        // A 0.16 x 0.06 x 0.21 box, as a real textured_simple.obj would describe it (quads).
        let (x, y, z) = (0.08, 0.03, 0.105);
        let mut obj = String::new();
        for i in 0..8 {
            let s = |b: usize| if i & b != 0 { 1.0 } else { -1.0 };
            obj += &format!("v {} {} {}\n", s(1) * x, s(2) * y, s(4) * z);
        }
        obj += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
        std::fs::write(mesh_dir.join("textured_simple.obj"), obj).unwrap();
        let out = dir.path().join("ycb.png");
        let o = reorient(&[
            "render",
            "--seed",
            "2",
            "--ycb-dir",
            dir.path().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(std::fs::metadata(&out).unwrap().len() > 1000);
    }

    #[test]
    fn episode_json_reports_the_outcome() {
        let o = reorient(&["episode", "--seed", "2", "--task-index", "1", "--planner", "random", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["planner"], "random");
        assert_eq!(v["seed"], 2);
        assert_eq!(v["task_index"], 1);
        for key in ["needs_reorientation", "reorient_success", "place_success", "success"] {
            assert!(v[key].is_boolean(), "{key}: {}", v[key]);
        }
        assert!(v["failure"].is_null() || v["failure"].is_string());
        assert!(v["planning_ms"].is_null() || v["planning_ms"].as_f64().unwrap() >= 0.0);
        // A successful episode has its metrics; a failed one says why.
        if v["success"] == true {
            assert!(v["adds_auc"].as_f64().unwrap() > 0.9 && v["facing_error_deg"].as_f64().unwrap() <= 20.0);
        } else {
            assert!(v["failure"].is_string());
        }
    }

    /// Scene 3's task 2 asks for "the heaviest object" in a pile holding a bleach cleanser, a
    /// mustard bottle and a pitcher: `perceive` answers as the perception process does, with the
    /// pose the planners start from; `--network-only` is the network's answer without a pose.
    #[test]
    fn perceive_resolves_a_relative_reference_and_estimates_the_pose() {
        let scene = reorient(&["scene", "--seed", "3", "--json"]);
        assert!(scene.status.success(), "{}", stderr(&scene));
        let scene: serde_json::Value = serde_json::from_slice(&scene.stdout).unwrap();
        let task = &scene["tasks"][2];
        assert!(task["prompt"].as_str().unwrap().contains("heaviest"), "{task}");
        let truth = &scene["objects"][task["target_index"].as_u64().unwrap() as usize];

        let o = reorient(&["perceive", "--seed", "3", "--task-index", "2", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["target"], task["target_class"], "{v}");
        assert_eq!(v["reason"], serde_json::Value::Null, "{v}");
        let at = |p: &serde_json::Value| -> Vec<f64> {
            p["position"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
        };
        let (estimated, actual) = (at(&v["pose"]), at(truth));
        let off = estimated.iter().zip(&actual).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!(off < 0.02, "estimated {estimated:?}, truth {actual:?}");
        assert!(v["mask_iou"].as_f64().unwrap() >= 0.35, "{v}");

        let o = reorient(&["perceive", "--seed", "3", "--task-index", "2", "--network-only", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(v["pose"].is_null() && v["mask_iou"].is_null(), "{v}");
        assert!(v["predicted"].is_string(), "{v}");
    }

    #[test]
    fn unknown_planner_is_a_clear_error() {
        let o = reorient(&["episode", "--seed", "2", "--planner", "magic"]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(e.contains("unknown planner \"magic\"") && e.contains("random, search"), "{e}");
    }

    #[test]
    fn render_with_the_episode_adds_a_row() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.png");
        let with = dir.path().join("episode.png");
        let a = reorient(&["render", "--seed", "2", "--task-index", "1", "--out", plain.to_str().unwrap()]);
        let b = reorient(&[
            "render",
            "--seed",
            "2",
            "--task-index",
            "1",
            "--episode",
            "--planner",
            "random",
            "--out",
            with.to_str().unwrap(),
        ]);
        assert!(a.status.success() && b.status.success(), "{}", stderr(&b));
        // PNG height lives in bytes 20..24 of the IHDR chunk.
        let height = |p: &std::path::Path| {
            let bytes = std::fs::read(p).unwrap();
            u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]])
        };
        assert_eq!(height(&plain), 496);
        assert_eq!(height(&with), 736);
    }

    #[test]
    fn datagen_writes_resumable_shards_and_an_index() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        let args = [
            "datagen",
            "--scenes",
            "2",
            "--out",
            out,
            "--candidates",
            "2",
            "--execute-every",
            "0",
            "--seed-base",
            "5",
        ];
        let first = reorient(&args);
        assert!(first.status.success(), "{}", stderr(&first));
        let table = String::from_utf8_lossy(&first.stdout).into_owned();
        assert!(table.contains("| 1 | 2 | 4 |"), "{table}");
        let index: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("index.json")).unwrap()).unwrap();
        assert_eq!(index["complete"], true);
        assert_eq!(index["shards"][0]["file"], "shard-00000.npz");
        let again = reorient(&args);
        assert!(stderr(&again).contains("1 finished already, 0 to do"), "{}", stderr(&again));
    }

    #[test]
    fn datagen_bad_arguments_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        let o = reorient(&["datagen", "--scenes", "4", "--out", out, "--shard", "3/2"]);
        assert!(
            !o.status.success() && stderr(&o).contains("--shard \"3/2\": need 0 <= I < N"),
            "{}",
            stderr(&o)
        );
        let o = reorient(&["datagen", "--scenes", "0", "--out", out]);
        assert!(!o.status.success() && stderr(&o).contains("--scenes 0"), "{}", stderr(&o));
    }

    #[test]
    fn eval_is_deterministic_and_resumes() {
        let dir = tempfile::tempdir().unwrap();
        let eval = |out: &Path| {
            let o = reorient(&[
                "eval",
                "--planners",
                "random",
                "--tasks",
                "4",
                "--seeds",
                "2",
                "--seed-base",
                "300",
                "--threads",
                "2",
                "--out",
                out.to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("table.json")).unwrap()).unwrap();
            // Outcomes are deterministic; planning times are wall clock and are not compared.
            let p = &v["planners"][0];
            let keys = ["episodes", "tasks", "reorient_pct", "place_pct", "overall_pct", "single_seed_pct"];
            (v["settings"].clone(), keys.map(|k| p[k].clone()))
        };
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let first = eval(&a);
        assert_eq!(first, eval(&b), "same seeds, same table");
        assert_eq!(first.0, 4);
        assert_eq!(first.1[0], 8);
        let svg = std::fs::read_to_string(a.join("success_vs_time.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("random") && svg.trim_end().ends_with("</svg>"));
        // The PNG plot: the first planner's dot and bar in its colour (#1f77b4).
        let png = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(a.join("success_vs_time.png")).unwrap(),
        ));
        let mut reader = png.read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!((info.width, info.height, info.color_type), (640, 400, png::ColorType::Rgb));
        let coloured = rgb.chunks_exact(3).filter(|p| p == &[0x1f, 0x77, 0xb4]).count();
        assert!(coloured > 80, "{coloured} pixels in the first planner's colour");
        // An interrupted run: the last episode lost and the one before cut in half.
        let log = a.join("episodes.jsonl");
        let text = std::fs::read_to_string(&log).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let kept = format!("{}\n{}", lines[..6].join("\n"), &lines[6][..lines[6].len() / 2]);
        std::fs::write(&log, kept).unwrap();
        assert_eq!(eval(&a), first, "a resumed run gives the uninterrupted table");
    }

    #[test]
    fn eval_and_episode_reject_unknown_planners() {
        let dir = tempfile::tempdir().unwrap();
        let o = reorient(&[
            "eval",
            "--planners",
            "random,magic",
            "--tasks",
            "2",
            "--out",
            dir.path().to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains("unknown planner \"magic\""), "{}", stderr(&o));
        let o = reorient(&["episode", "--seed", "1", "--planner", "magic"]);
        assert!(!o.status.success() && stderr(&o).contains("reorientdiff"), "{}", stderr(&o));
    }
}

mod profile_cli {
    //! `reorient profile` on synthetic runs written with `record`, checked against their headers.

    use std::path::Path;
    use std::process::{Command, Output};

    use msgs::{GraspSet, Header, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt};
    use record::{Kind, Message, Recorder, RecorderOptions};

    const MS: u64 = 1_000_000;

    fn reorient(args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_reorient")).args(args).output().expect("run reorient")
    }

    /// Records `msg` of `episode` captured at `capture` ms, its stage running `start..end` ms.
    fn put<T: msgs::Message>(
        rec: &mut Recorder,
        msg: &mut T,
        episode: u64,
        capture: u64,
        (start, end): (u64, u64),
    ) {
        *msg.header_mut() = Header {
            stage_start_ns: start * MS,
            stage_end_ns: end * MS,
            ..Header::new(T::TOPIC, episode, 0, 9, capture * MS)
        };
        rec.record(Message::encode(&*msg, end * MS)).unwrap();
    }

    /// Three episodes; stage times in ms: (episode, capture, perception, grasp, sampler,
    /// executor, plan ready after the capture). The third was interrupted after perception.
    fn write(path: &Path, kind: Kind) {
        let options = RecorderOptions { kind, foxglove: false, ..RecorderOptions::default() };
        let mut rec = Recorder::create(path, options).unwrap();
        let episodes = [
            (1, 1_000, (1_002, 1_122), Some(((1_123, 1_153), (1_154, 1_214), (1_216, 1_616), 345.0))),
            (2, 3_000, (3_002, 3_142), Some(((3_143, 3_173), (3_174, 3_874), (3_876, 4_376), 1_004.0))),
            (3, 5_000, (5_002, 5_102), None),
        ];
        for (episode, c, perception, rest) in episodes {
            let camera = (c, c + 1);
            put(&mut rec, &mut *msgs::zeroed::<TaskPrompt>(), episode, c, camera);
            put(&mut rec, &mut *msgs::zeroed::<SceneTruth>(), episode, c, camera);
            put(&mut rec, &mut *msgs::zeroed::<RgbdFrame>(), episode, c, camera);
            put(&mut rec, &mut *msgs::zeroed::<SceneTask>(), episode, c, perception);
            let Some((grasp, sampler, executor, planning)) = rest else { continue };
            let mut grasps = msgs::zeroed::<GraspSet>();
            (grasps.pick_count, grasps.place_count) = (3, 2);
            put(&mut rec, &mut *grasps, episode, c, grasp);
            let mut batch = msgs::zeroed::<PoseBatch>();
            batch.count = 40;
            put(&mut rec, &mut *batch, episode, c, sampler);
            let mut outcome = msgs::zeroed::<Outcome>();
            (outcome.planning_ms, outcome.success) = (planning, 1);
            put(&mut rec, &mut *outcome, episode, c, executor);
        }
        rec.finish().unwrap();
    }

    #[test]
    fn profile_reports_latencies_from_the_headers_and_writes_a_trace() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run.mcap");
        write(&run, Kind::Run);
        let out = dir.path().join("out");
        let o = reorient(&[
            "profile",
            run.to_str().unwrap(),
            "--budget-ms",
            "1000",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{}{stdout}", String::from_utf8_lossy(&o.stderr));
        // Perception 120, 140 and 100 ms (nearest-rank p50 120), each 1 ms after the frame.
        let row = "| perception | perception | 3 | 120 ms | 120 ms | 140 ms | 140 ms | 140 ms | 1.00 ms | 1.00 ms |";
        assert!(stdout.contains(row), "{stdout}");
        let row =
            "| sampler | sampler | 2 | 380 ms | 60.0 ms | 700 ms | 700 ms | 700 ms | 1.00 ms | 1.00 ms |";
        assert!(stdout.contains(row), "{stdout}");
        // Capture to outcome 616 ms, of which perception 120 ms (19%).
        let row = "| 1 | success | 345 ms | 616 ms | camera 1 ms (0%) > wait camera->perception 1 ms (0%) > perception 120 ms (19%)";
        assert!(stdout.contains(row), "{stdout}");
        assert!(stdout.contains("| 2 | success | 1004 ms OVER | 1376 ms |"), "{stdout}");
        // Episode 2 is 4 ms over; its sampler took 700 ms of a share of 1000 * 60 / 344 ms (the
        // medians of the steps up to the plan: 1 + 1 + 120 + 1 + 30 + 1 + 60 + 2 + 128 ms).
        assert!(stdout.contains("budget: 1 of 2 measured episodes over 1000 ms"), "{stdout}");
        assert!(
            stdout.contains("| 2 | 1004 ms | 4.00 ms | sampler | 700 ms | 174 ms | sampler 700 ms |"),
            "{stdout}"
        );
        let missing = "- episode 3: no outcome (last stage: perception); missing reorient/grasp_set, \
                       reorient/pose_batch, reorient/outcome";
        assert!(stdout.contains(missing), "{stdout}");
        let trace: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("trace.json")).unwrap()).unwrap();
        let events = trace["traceEvents"].as_array().unwrap();
        for e in events {
            assert!(e["name"].is_string() && e["ph"].is_string() && e["ts"].is_number(), "{e}");
            assert!(e["pid"].is_u64() && e["tid"].is_u64(), "{e}");
        }
        let perception: Vec<f64> = events
            .iter()
            .filter(|e| e["ph"] == "X" && e["name"] == "perception")
            .map(|e| e["dur"].as_f64().unwrap())
            .collect();
        assert_eq!(perception, [120_000.0, 140_000.0, 100_000.0]);
        for svg in ["timeline.svg", "histogram.svg"] {
            let text = std::fs::read_to_string(out.join(svg)).unwrap();
            assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{svg}");
        }
    }

    #[test]
    fn profile_refuses_what_is_not_a_run_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let scenes = dir.path().join("scenes.mcap");
        write(&scenes, Kind::SceneSet);
        let o = reorient(&["profile", scenes.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("scenes.mcap") && err.contains("not a run"), "{err}");
        let text = dir.path().join("notes.txt");
        std::fs::write(&text, "not a recording\n").unwrap();
        let o = reorient(&["profile", text.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains("notes.txt") && err.contains("not an MCAP file"),
            "{err}"
        );
    }
}
