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
            // The prompt says the level in one of the generator's phrases, and the face by name.
            let prompt = t["prompt"].as_str().unwrap().to_lowercase();
            let level: world::Level = t["level"].as_str().unwrap().parse().unwrap();
            let phrases = 0..world::instruction::LEVEL_PHRASES;
            assert!(
                phrases.map(|k| world::instruction::level_phrase(level, k)).any(|p| prompt.contains(p)),
                "{prompt}"
            );
            assert!(prompt.contains(t["face"].as_str().unwrap()), "{prompt}");
            assert!(t["template"].as_u64().unwrap() < world::instruction::TEMPLATES.len() as u64);
            assert!(t["held_out_template"].is_boolean());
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

    /// Instructions as people say them (validation sentences): a paraphrase is read and asked
    /// as its template, a named object that is not in the pile is refused for not being seen,
    /// and a sentence about nothing in the catalogue for naming nothing known.
    #[test]
    fn perceive_reads_paraphrases_and_refuses_absent_objects_with_the_reason() {
        let perceive = |seed: &str, prompt: &str| -> serde_json::Value {
            // The sentences' reading, on the twin's exact frames.
            let o = reorient(&["perceive", "--seed", seed, "--prompt", prompt, "--json", "--world", "ideal"]);
            assert!(o.status.success(), "{}", stderr(&o));
            serde_json::from_slice(&o.stdout).unwrap()
        };
        let v = perceive(
            "100046",
            "can you shelve the box of crackers up high with the label turned to the right",
        );
        assert_eq!(v["asked"], "Reorient the cracker box to face right and place it on the top shelf", "{v}");
        assert_eq!(
            (&v["target"], &v["level"], &v["face"]),
            (&"003_cracker_box".into(), &"top".into(), &"right".into()),
            "{v}"
        );
        assert!(v["pose"].is_object(), "{v}");
        let v = perceive("100013", "crackers on the middle one, label to the back please");
        assert!(v["target"].is_null(), "{v}");
        let why = v["reason"].as_str().unwrap();
        assert!(why.contains("003_cracker_box") && !why.contains("names no known object"), "{v}");
        let v = perceive("100013", "put the pear on the top shelf facing front");
        assert!(
            v["target"].is_null() && v["reason"].as_str().unwrap().contains("names no known object"),
            "{v}"
        );
    }

    /// `language` asks each sentence of scenes that fit it and judges the answers: the
    /// template sentence of scene 3's relative task is answered, a sentence naming nothing in
    /// the catalogue is refused as such, and each trial is written down.
    #[test]
    fn language_judges_sentences_over_scenes() {
        let dir = tempfile::tempdir().unwrap();
        let prompts = dir.path().join("prompts.toml");
        std::fs::write(
            &prompts,
            "[[sentence]]\ntext = \"put the banana on the top shelf facing front\"\nclass = \"absent\"\n\n\
             [[sentence]]\ntext = \"place the sugar box on the middle shelf facing left\"\n\
             class = \"004_sugar_box\"\nlevel = \"middle\"\nface = \"left\"\n",
        )
        .unwrap();
        let out = dir.path().join("run");
        let o = reorient(&[
            "language",
            "--prompts",
            prompts.to_str().unwrap(),
            "--seed-base",
            "0",
            "--scenes",
            "8",
            "--per-sentence",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let table = String::from_utf8_lossy(&o.stdout);
        assert!(table.contains("| prompts.toml | nothing in the catalogue | 1 | 100.0 |"), "{table}");
        let trials: Vec<serde_json::Value> = std::fs::read_to_string(out.join("trials.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        // The banana once; the sugar box in one scene that has it and one that has not, each
        // with its template twin.
        assert_eq!(trials.len(), 5, "{trials:?}");
        let banana = &trials[0];
        assert_eq!(banana["verdict"], "right", "{banana}");
        assert!(banana["reason"].as_str().unwrap().contains("names no known object"), "{banana}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("language.json")).unwrap()).unwrap();
        assert!(summary["rows"].as_array().unwrap().len() >= 4, "{summary}");
    }

    #[test]
    fn language_refuses_a_bad_sentence_file_naming_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let prompts = dir.path().join("bad.toml");
        for (body, expected) in [
            ("[[sentence]]\ntext = \"the mug\"\nclass = \"mug\"\n", "sentence 1 (\"the mug\"): class"),
            (
                "[[sentence]]\ntext = \"the drill up top\"\nclass = \"035_power_drill\"\nlevel = \"top\"\n",
                "level and face are both needed",
            ),
            (
                "[[sentence]]\ntext = \"x\"\nrefers = \"biggest\"\nlevel = \"top\"\nface = \"left\"\n",
                "refers \"biggest\"",
            ),
            ("[[sentence]]\ntext = \"x\"\nclass = \"absent\"\ncolour = \"red\"\n", "colour"),
        ] {
            std::fs::write(&prompts, body).unwrap();
            let o = reorient(&["language", "--prompts", prompts.to_str().unwrap()]);
            let e = stderr(&o);
            assert!(!o.status.success() && e.contains("bad.toml") && e.contains(expected), "{e}");
        }
    }

    #[test]
    fn unknown_planner_is_a_clear_error() {
        let o = reorient(&["episode", "--seed", "2", "--planner", "magic"]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(e.contains("unknown planner \"magic\"") && e.contains("random, random-ik, search"), "{e}");
    }

    #[test]
    fn a_budget_that_is_no_positive_number_is_a_clear_error() {
        for budget in ["--budget-ms=0", "--budget-ms=-5", "--budget-ms=NaN"] {
            let dir = tempfile::tempdir().unwrap();
            let o = reorient(&[
                "eval",
                "--planners",
                "random",
                "--tasks",
                "1",
                "--seeds",
                "1",
                budget,
                "--out",
                dir.path().to_str().unwrap(),
            ]);
            let e = stderr(&o);
            assert!(!o.status.success() && e.contains("--budget-ms") && e.contains("positive"), "{e}");
        }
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
    fn datagen_in_parts_is_the_one_process_data_set_byte_for_byte() {
        let dir = tempfile::tempdir().unwrap();
        let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
        let scenes = (3 * datagen::SHARD_SCENES).to_string();
        let run = |out: &str, shard: Option<&str>| {
            let mut args = vec!["datagen", "--scenes", &scenes, "--candidates", "2", "--execute-every", "0"];
            args.extend(["--seed-base", "40", "--threads", "1", "--out", out]);
            if let Some(s) = shard {
                args.extend(["--shard", s]);
            }
            let o = reorient(&args);
            assert!(o.status.success(), "{}", stderr(&o));
            stderr(&o)
        };
        run(&d("whole"), None);
        // Two parts into one directory: part 2 of 2 holds shard 1 alone, part 1 shards 0 and 2.
        assert!(run(&d("parts"), Some("2/2")).contains("part 2/2 (1 shards), 0 finished already, 1 to do"));
        assert!(run(&d("parts"), Some("1/2")).contains("part 1/2 (2 shards), 0 finished already, 2 to do"));
        let files = |name: &str| -> Vec<String> {
            let mut f: Vec<String> = std::fs::read_dir(dir.path().join(name))
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            f.sort();
            f
        };
        let listed = files("whole");
        assert_eq!(listed, files("parts"));
        assert_eq!(listed.iter().filter(|f| f.ends_with(".npz")).count(), 3, "{listed:?}");
        for f in listed.iter().filter(|f| f.ends_with(".npz") || f.ends_with(".json")) {
            let read = |name: &str| std::fs::read(dir.path().join(name).join(f)).unwrap();
            assert!(read("whole") == read("parts"), "{f} differs");
        }
    }

    #[test]
    fn datagen_bad_arguments_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        for v in ["3/2", "0/2"] {
            let o = reorient(&["datagen", "--scenes", "4", "--out", out, "--shard", v]);
            let e = stderr(&o);
            assert!(!o.status.success() && e.contains(&format!("'{v}'")) && e.contains("1 <= I <= N"), "{e}");
        }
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
            // The default regime is the robot's: what it perceives.
            assert_eq!(v["regime"], "belief");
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

    /// `reorient eval` with the small run's settings plus `extra`; panics unless it succeeds.
    fn small_eval(base: &[&str], extra: &[&str]) {
        let mut args = vec!["eval", "--planners", "random", "--seed-base", "300", "--threads", "2"];
        args.extend(base);
        args.extend(extra);
        if !extra.contains(&"--budget-ms") {
            // A budget no debug build under the other tests' load runs past: the runs compared
            // give the same successes whatever the clock.
            args.extend(["--budget-ms", "600000"]);
        }
        let o = reorient(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }

    /// Each path at which `a` and `b` differ, with both values.
    fn json_differences(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Vec<String> {
        use serde_json::Value;
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                let null = Value::Null;
                keys.into_iter()
                    .flat_map(|k| {
                        json_differences(
                            x.get(k).unwrap_or(&null),
                            y.get(k).unwrap_or(&null),
                            &format!("{path}.{k}"),
                        )
                    })
                    .collect()
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .flat_map(|(i, (u, v))| json_differences(u, v, &format!("{path}[{i}]")))
                .collect(),
            _ if a == b => Vec::new(),
            _ => vec![format!("{path}: {a} against {b}")],
        }
    }

    fn read_json(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn eval_shards_merged_give_the_unsharded_table() {
        let dir = tempfile::tempdir().unwrap();
        let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
        let base = ["--tasks", "4", "--seeds", "2"];
        small_eval(&base, &["--out", &d("whole")]);
        small_eval(&base, &["--shard", "1/2", "--out", &d("s1")]);
        small_eval(&base, &["--shard", "2/2", "--out", &d("s2")]);
        // The shards in either order.
        let o = reorient(&["eval", "--merge", &format!("{},{}", d("s2"), d("s1")), "--out", &d("merged")]);
        assert!(o.status.success(), "{}", stderr(&o));
        // table.json without its wall-clock figures (planning and stage times; their count stays).
        let table = |name: &str| {
            let mut v = read_json(&dir.path().join(name).join("table.json"));
            for p in v["planners"].as_array_mut().unwrap() {
                let p = p.as_object_mut().unwrap();
                assert!(p.remove("stage_ms_mean").is_some() && p.remove("replanning_ms_mean").is_some());
                let n = p["planning_ms"]["n"].clone();
                p["planning_ms"] = serde_json::json!({ "n": n });
                // Counts stay; the times go, and the budget share with them (an episode near
                // the budget lands on either side of it from run to run).
                let all = p["planning_ms_all_episodes"].as_object_mut().unwrap();
                assert!(all.remove("p50").is_some() && all.remove("p99").is_some());
                assert!(all.remove("within_budget_pct").is_some());
            }
            v
        };
        let whole = table("whole");
        let differ = json_differences(&table("merged"), &whole, "table");
        assert!(differ.is_empty(), "merged against whole: {differ:#?}");
        assert_eq!(whole["planners"][0]["episodes"], 8);
        for s in ["s1", "s2"] {
            assert_eq!(table(s)["planners"][0]["episodes"], 4, "{s} holds half the episodes");
        }
        // Every episode's outcome, wall-clock times left out, is the unsharded run's.
        let episodes = |name: &str| -> std::collections::BTreeMap<String, serde_json::Value> {
            let text = std::fs::read_to_string(dir.path().join(name).join("episodes.jsonl")).unwrap();
            text.lines()
                .map(|l| {
                    let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                    v.as_object_mut().unwrap().retain(|k, _| !k.ends_with("_ms"));
                    (v["key"].as_str().unwrap().to_string(), v)
                })
                .collect()
        };
        assert_eq!(episodes("merged").len(), 8);
        assert_eq!(episodes("merged"), episodes("whole"));
        for name in ["table.md", "success_vs_time.svg", "success_vs_time.png"] {
            assert!(dir.path().join("merged").join(name).is_file(), "{name}");
        }
        // The merged directory records the unsharded run's settings; a shard records its part.
        let settings = |name: &str| read_json(&dir.path().join(name).join("settings.json"));
        assert_eq!(settings("merged"), settings("whole"));
        assert_eq!(settings("whole")["shard"], serde_json::json!({ "index": 1, "count": 1 }));
        assert_eq!(settings("s2")["shard"], serde_json::json!({ "index": 2, "count": 2 }));
        for field in ["planners", "tasks", "seeds", "seed_base", "steps", "keep", "w_c", "w_feas", "sigma_g"]
        {
            assert!(settings("s2").get(field).is_some(), "settings.json lacks {field}");
        }
    }

    #[test]
    fn eval_bad_shard_values_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        for v in ["0/2", "3/2", "x", "1/0"] {
            let o = reorient(&["eval", "--planners", "random", "--shard", v, "--out", out.to_str().unwrap()]);
            let e = stderr(&o);
            assert!(!o.status.success() && e.contains("--shard") && e.contains(&format!("'{v}'")), "{e}");
            assert!(e.contains("1 <= I <= N") && !e.contains("panicked"), "{e}");
        }
        assert!(!out.exists());
        let o = reorient(&["eval", "--merge", "a,b", "--tasks", "3", "--out", out.to_str().unwrap()]);
        assert!(!o.status.success() && stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    }

    #[test]
    fn eval_merge_refuses_other_settings_overlaps_and_gaps() {
        let dir = tempfile::tempdir().unwrap();
        let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
        let base = ["--tasks", "2", "--seeds", "1"];
        small_eval(&base, &["--shard", "1/2", "--out", &d("s1")]);
        small_eval(&base, &["--shard", "2/2", "--out", &d("s2")]);
        small_eval(&base, &["--shard", "2/2", "--steps", "10", "--out", &d("s2_k10")]);
        let merge = |dirs: &[&str]| {
            let dirs: Vec<String> = dirs.iter().map(|n| d(n)).collect();
            reorient(&["eval", "--merge", &dirs.join(","), "--out", &d("merged")])
        };
        let refused = |o: &Output, needles: &[&str]| {
            let e = stderr(o);
            assert!(!o.status.success(), "{e}");
            for n in needles {
                assert!(e.contains(n), "{n:?} not in {e}");
            }
        };
        // Other settings: the field and both values.
        let o = merge(&["s1", "s2_k10"]);
        refused(&o, &["shards of different settings", "steps: 20 in", "10 in"]);
        assert!(stderr(&o).contains(&d("s2_k10")), "{}", stderr(&o));
        // The same part twice.
        std::fs::create_dir(d("s1_again")).unwrap();
        for f in ["settings.json", "episodes.jsonl"] {
            std::fs::copy(dir.path().join("s1").join(f), dir.path().join("s1_again").join(f)).unwrap();
        }
        refused(&merge(&["s1", "s1_again", "s2"]), &["shard 1/2 given twice"]);
        // A part missing, or unfinished.
        refused(&merge(&["s1"]), &["shard 2/2 missing"]);
        std::fs::create_dir(d("s2_cut")).unwrap();
        std::fs::copy(
            dir.path().join("s2").join("settings.json"),
            dir.path().join("s2_cut").join("settings.json"),
        )
        .unwrap();
        std::fs::write(dir.path().join("s2_cut").join("episodes.jsonl"), "").unwrap();
        refused(&merge(&["s1", "s2_cut"]), &["(shard 2/2) has 0 of its 1 episodes"]);
        // An unsharded run is not a part of a split in two.
        small_eval(&base, &["--out", &d("whole")]);
        refused(&merge(&["s1", "whole"]), &["parts of different splits"]);
        assert!(!dir.path().join("merged").join("table.json").exists());
        // The matching parts merge, judged by the budget their tables were.
        let o = merge(&["s1", "s2"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let merged = read_json(&dir.path().join("merged").join("table.json"));
        assert_eq!(merged["planners"][0]["episodes"], 2);
        assert_eq!(merged["budget_ms"], 600000.0);
        // Parts judged by different budgets: only a budget given says which is meant.
        small_eval(&base, &["--shard", "2/2", "--budget-ms", "2500", "--out", &d("s2")]);
        refused(
            &merge(&["s1", "s2"]),
            &["judged by a budget of 600000 ms", "by 2500 ms", "give --budget-ms"],
        );
        let dirs = format!("{},{}", d("s1"), d("s2"));
        let o = reorient(&["eval", "--merge", &dirs, "--budget-ms", "2500", "--out", &d("merged")]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(read_json(&dir.path().join("merged").join("table.json"))["budget_ms"], 2500.0);
    }

    #[test]
    fn eval_resume_with_other_settings_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let out = out.to_str().unwrap();
        let eval = |extra: &[&str]| {
            let mut args = vec!["eval", "--planners", "random", "--tasks", "1", "--seeds", "1", "--out", out];
            args.extend(extra);
            reorient(&args)
        };
        let o = eval(&["--seed-base", "300"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let lines =
            || std::fs::read_to_string(Path::new(out).join("episodes.jsonl")).unwrap().lines().count();
        assert_eq!(lines(), 1);
        let refused = |o: &Output, needles: &[&str]| {
            let e = stderr(o);
            assert!(
                !o.status.success() && e.contains("settings.json holds episodes of other settings"),
                "{e}"
            );
            for n in needles {
                assert!(e.contains(n), "{n:?} not in {e}");
            }
        };
        let o = eval(&["--seed-base", "300", "--steps", "10", "--w-feas", "2"]);
        refused(&o, &["steps: 20 there, 10 in this run", "w_feas: null there, 2.0 in this run"]);
        refused(&eval(&["--seed-base", "300", "--shard", "1/2"]), &["shard.count: 1 there, 2 in this run"]);
        refused(&eval(&["--seed-base", "301"]), &["seed_base: 300 there, 301 in this run"]);
        refused(
            &eval(&["--seed-base", "300", "--regime", "oracle"]),
            &["regime: \"belief\" there, \"oracle\" in this run"],
        );
        assert_eq!(lines(), 1, "nothing was run into the directory");
        // The same settings with another thread count resume (nothing left to run).
        let o = eval(&["--seed-base", "300", "--threads", "1"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(lines(), 1);
    }
}

mod profile_cli {
    //! `reorient profile` on synthetic runs written with `record`, checked against their headers.

    use std::path::Path;
    use std::process::{Command, Output};

    use msgs::{GraspSet, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt};
    use record::{Kind, Recorder, RecorderOptions};

    fn reorient(args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_reorient")).args(args).output().expect("run reorient")
    }

    /// Records `msg` of `episode` captured at `capture` ms, its stage running `start..end` ms.
    fn put<T: msgs::Message>(rec: &mut Recorder, msg: &mut T, episode: u64, capture: u64, stage: (u64, u64)) {
        super::put_stamped(rec, msg, (episode, 0, 9), capture, stage);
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
        for chart in ["timeline", "histogram"] {
            let text = std::fs::read_to_string(out.join(format!("{chart}.svg"))).unwrap();
            assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{chart}");
            let png = std::fs::read(out.join(format!("{chart}.png"))).unwrap();
            assert_eq!(&png[1..4], b"PNG", "{chart}");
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

mod compare_cli {
    //! `reorient compare` on synthetic runs written with `record`, and on eval and bench
    //! outputs written by hand.

    use std::path::Path;
    use std::process::{Command, Output};

    use msgs::{GraspSet, Outcome, PoseBatch, RgbdFrame, SceneTask, SceneTruth, TaskPrompt, Text};
    use record::{Recorder, RecorderOptions};
    use serde_json::{Value, json};

    fn reorient(args: &[&Path]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_reorient")).args(args).output().expect("run reorient")
    }

    fn compare(a: &Path, b: &Path, flags: &[&str]) -> (Output, String) {
        let mut args: Vec<&Path> = vec![Path::new("compare"), a, b];
        args.extend(flags.iter().map(Path::new));
        let o = reorient(&args);
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        (o, text)
    }

    fn json_of(o: &Output) -> Value {
        serde_json::from_slice(&o.stdout).expect("--json prints JSON")
    }

    /// Records `msg` of `episode` (episode seed = episode) captured at `capture` ms, its stage
    /// running `start..end` ms.
    fn put<T: msgs::Message>(rec: &mut Recorder, msg: &mut T, episode: u64, capture: u64, stage: (u64, u64)) {
        super::put_stamped(rec, msg, (episode, episode - 1, episode), capture, stage);
    }

    /// A run of `n` episodes, 3 s apart: perception 50-52 ms, grasp `grasp(e)` ms, sampler 40
    /// ms, executor 200 ms with the plan 20 ms into it; the episodes in `failed` fail.
    fn write_run(path: &Path, n: u64, grasp: impl Fn(u64) -> u64, failed: &[u64]) {
        let metadata = vec![("planner".to_string(), "reorientdiff".to_string())];
        let options = RecorderOptions { foxglove: false, metadata, ..RecorderOptions::default() };
        let mut rec = Recorder::create(path, options).unwrap();
        for e in 1..=n {
            let c = 3_000 * e;
            let mut truth = msgs::zeroed::<SceneTruth>();
            (truth.scene_seed, truth.task_index) = (200_000 + e, (e % 4) as u32);
            put(&mut rec, &mut *truth, e, c, (c - 500, c - 499));
            put(&mut rec, &mut *msgs::zeroed::<TaskPrompt>(), e, c, (c, c + 1));
            put(&mut rec, &mut *msgs::zeroed::<RgbdFrame>(), e, c, (c, c + 1));
            let perception = (c + 2, c + 52 + e % 3);
            put(&mut rec, &mut *msgs::zeroed::<SceneTask>(), e, c, perception);
            let grasps = (perception.1 + 1, perception.1 + 1 + grasp(e));
            let mut set = msgs::zeroed::<GraspSet>();
            (set.pick_count, set.place_count) = (3, 2);
            put(&mut rec, &mut *set, e, c, grasps);
            let sampler = (grasps.1 + 1, grasps.1 + 41);
            let mut batch = msgs::zeroed::<PoseBatch>();
            batch.count = 40;
            put(&mut rec, &mut *batch, e, c, sampler);
            let executor = (sampler.1 + 1, sampler.1 + 201);
            let mut outcome = msgs::zeroed::<Outcome>();
            outcome.planning_ms = (executor.0 + 20 - c) as f64;
            if failed.contains(&e) {
                outcome.failure = Text::new("failure", "no_path").unwrap();
            } else {
                outcome.success = 1;
            }
            put(&mut rec, &mut *outcome, e, c, executor);
        }
        rec.finish().unwrap();
    }

    #[test]
    fn a_slower_stage_and_a_changed_outcome_of_recorded_runs() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, again) =
            (dir.path().join("a.mcap"), dir.path().join("b.mcap"), dir.path().join("again.mcap"));
        // B: grasp 200 ms slower (everything after it later), episode 3 failed.
        write_run(&a, 8, |e| 8 + e % 3, &[]);
        write_run(&again, 8, |e| 8 + (e + 1) % 3, &[]);
        write_run(&b, 8, |e| 208 + e % 3, &[3]);

        // The same run with other timing noise: nothing crossed, every message identical.
        let (o, log) = compare(&a, &again, &["--max-slowdown", "20", "--max-success-drop", "0"]);
        assert!(o.status.success(), "{log}");
        assert!(log.contains("every message identical") && log.contains(": 0 crossed"), "{log}");
        assert!(log.contains("0 of 8 matched episodes changed"), "{log}");
        assert!(
            log.contains("| reorientdiff | 8/8 100% (68-100%) | 8/8 100% (68-100%) | +0.0 pp |"),
            "{log}"
        );

        let (o, log) = compare(&a, &b, &["--max-slowdown", "20"]);
        assert!(!o.status.success(), "{log}");
        // Grasp, and end to end and planning after it, are slower; the other stages are not.
        for stage in ["grasp", "end to end", "planning"] {
            assert!(
                log.contains(&format!("CROSSED slowdown: reorientdiff {stage}: median")),
                "{stage}: {log}"
            );
        }
        for stage in ["camera", "perception", "sampler", "executor"] {
            assert!(!log.contains(&format!("CROSSED slowdown: reorientdiff {stage}:")), "{stage}: {log}");
        }
        assert!(log.contains("| reorientdiff | grasp | 8 -> 8 | 9.00 ms -> 209 ms |"), "{log}");
        assert!(log.contains("error: 3 thresholds crossed: slowdown of reorientdiff grasp (+2222%), slowdown of reorientdiff end to end"), "{log}");
        assert!(log.contains("| 3 | success | failed (no_path) |"), "{log}");
        assert!(
            log.contains(
                "first message that differs: reorient/outcome message 2 (episode 3): field `success`"
            ),
            "{log}"
        );

        let (o, _) = compare(&a, &b, &["--json", "--max-success-drop", "10"]);
        assert!(!o.status.success());
        let j = json_of(&o);
        let grasp = j["latency"].as_array().unwrap().iter().find(|r| r["stage"] == "grasp").unwrap();
        // Every B above every A: U = 64, delta 1, the shift 200 ms; p = 0.0009 (8 against 8).
        assert_eq!((grasp["u"].as_f64(), grasp["cliffs_delta"].as_f64()), (Some(64.0), Some(1.0)), "{grasp}");
        assert_eq!(grasp["shift_ms"].as_f64(), Some(200.0), "{grasp}");
        assert!(grasp["p"].as_f64().unwrap() < 0.001 && grasp["significant"] == true, "{grasp}");
        assert_eq!(grasp["flagged"], false, "no --max-slowdown: {grasp}");
        let s = &j["success"][0];
        assert_eq!((s["a"]["successes"].as_u64(), s["b"]["successes"].as_u64()), (Some(8), Some(7)));
        assert_eq!(s["change_pp"].as_f64(), Some(-12.5));
        assert_eq!(j["crossed"].as_array().unwrap().len(), 1, "{j}");
        assert_eq!(j["changed"], json!([{"episode": "3", "a": "success", "b": "failed (no_path)"}]));
        assert_eq!(j["messages"]["first"]["field"], "success");
        assert_eq!(j["messages"]["first"]["topic"], "reorient/outcome");
        assert_eq!(j["inputs"]["same"], true);

        // Other inputs: the episodes are not matched and the messages not compared.
        let other = dir.path().join("other.mcap");
        write_run(&other, 4, |_| 8, &[]);
        let opts = RecorderOptions { foxglove: false, ..RecorderOptions::default() };
        let moved = dir.path().join("moved.mcap");
        let mut w = Recorder::create(&moved, opts).unwrap();
        for mut m in record::read(&other).unwrap().messages {
            if m.topic == msgs::Topic::SceneTruth {
                let mut t = msgs::from_bytes::<SceneTruth>(&m.data).unwrap();
                t.scene_seed += 10;
                m.data = msgs::bytes_of(&*t).to_vec();
            }
            w.record(m).unwrap();
        }
        w.finish().unwrap();
        let (o, log) = compare(&other, &moved, &[]);
        assert!(o.status.success(), "{log}");
        assert!(
            log.contains("Inputs: not the same: episode 1: scene 200001 task 1 seed 1 against scene 200011"),
            "{log}"
        );
        assert!(
            log.contains("Episodes not matched (recordings of other inputs)") && !log.contains("Messages of"),
            "{log}"
        );
        // Planners differ: the rows are still paired.
        assert!(log.contains("planner reorientdiff / ?"), "{log}");
    }

    /// An eval row as `reorient eval` writes it (the fields compare reads).
    fn row(planner: &str, seed: u64, task: u64, k: u64, planning: f64, success: bool) -> Value {
        json!({
            "key": format!("{planner}/{seed}/{task}/{k}"), "planner": planner, "seed": seed,
            "task_index": task, "episode_seed": k, "success": success,
            "failure": if success { Value::Null } else { json!("no_path") },
            "planning_ms": planning, "perception_ms": 20.0 + k as f64, "grasps_ms": 8.0,
            "sampling_ms": 30.0 + task as f64, "motion_planning_ms": 12.0, "total_ms": 400.0 + planning,
        })
    }

    fn write_eval(dir: &Path, rows: &[Value], tail: &str) {
        std::fs::create_dir_all(dir).unwrap();
        let mut text: String = rows.iter().map(|r| format!("{r}\n")).collect();
        text.push_str(tail);
        std::fs::write(dir.join("episodes.jsonl"), text).unwrap();
    }

    #[test]
    fn eval_outputs_are_compared_per_planner_and_episode() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let mut rows_a = Vec::new();
        let mut rows_b = Vec::new();
        for (seed, task) in [(100_001, 2), (100_004, 0), (100_007, 3)] {
            for k in 0..4 {
                let i = (seed % 10 + 3 * k) as f64;
                let ok = k != 1;
                rows_a.push(row("reorientdiff", seed, task, k, 100.0 + i, ok));
                rows_a.push(row("m1m2-grid", seed, task, k, 300.0 + i, ok));
                // B: reorientdiff plans 50% slower; one m1m2-grid episode fails.
                rows_b.push(row("reorientdiff", seed, task, k, 1.5 * (100.0 + i), ok));
                rows_b.push(row("m1m2-grid", seed, task, k, 300.0 + i, ok && !(seed == 100_004 && k == 3)));
            }
        }
        write_eval(&a, &rows_a, "");
        // An interrupted run's cut-off last line is skipped, with a note.
        write_eval(&b, &rows_b, "{\"key\": \"m1m2-grid/1");
        let (o, log) = compare(&a, &b, &["--max-slowdown", "20", "--max-success-drop", "5"]);
        assert!(!o.status.success(), "{log}");
        assert!(
            log.contains("CROSSED slowdown: reorientdiff planning: median 107 ms -> 160 ms (+50%, over 20%)"),
            "{log}"
        );
        // The episode's total is significantly slower too, but by 11%: under the threshold.
        assert!(log.contains("| 1.11x (+11%) | +54.2 ms | +1.00 | <0.0001 | slower |"), "{log}");
        assert!(!log.contains("CROSSED slowdown: reorientdiff episode total"), "{log}");
        assert!(!log.contains("CROSSED slowdown: m1m2-grid"), "{log}");
        assert!(
            log.contains(
                "CROSSED success drop: m1m2-grid: 9/12 75% (47-91%) -> 8/12 67% (39-86%) (-8.3 pp, over 5 pp)"
            ),
            "{log}"
        );
        assert!(
            log.contains("| m1m2-grid scene 100004 task 0 seed 3 | success | failed (no_path) |"),
            "{log}"
        );
        assert!(log.contains("1 of 24 matched episodes changed"), "{log}");
        assert!(log.contains("incomplete lines skipped: 25"), "{log}");
        // Perception is unchanged: identical samples, p = 1.
        assert!(log.contains("| reorientdiff | perception | 12 -> 12 | 21.0 ms -> 21.0 ms |"), "{log}");

        // The same directory twice: nothing crossed, nothing changed.
        let (o, log) = compare(&a, &a, &["--max-slowdown", "0", "--max-success-drop", "0"]);
        assert!(o.status.success(), "{log}");
        assert!(log.contains("0 of 24 matched episodes changed") && log.contains(": 0 crossed"), "{log}");
    }

    #[test]
    fn bench_outputs_give_summaries_and_success_only() {
        let dir = tempfile::tempdir().unwrap();
        let bench = |name: &str, success: u64, p50: f64| {
            let d = dir.path().join(name);
            std::fs::create_dir_all(&d).unwrap();
            let spread = json!({"p50": p50, "p90": p50 * 1.5, "p99": p50 * 2.0, "max": p50 * 2.0});
            let run = json!({
                "planner": "m1m2-grid", "recorder": true, "episodes": 16, "outcomes": 16,
                "success": success, "planned": 14, "planning_ms": spread, "end_to_end_ms": spread,
                "stages_ms": {"perception": spread, "grasps": spread, "sampling": spread, "executor": spread},
                "budget_ms": 1000.0, "within_budget": 14, "throughput_per_s": 1.5, "restarts": 0,
            });
            let json = json!({"scenes": "recordings/demo.mcap", "repeat": 2, "runs": [run]});
            std::fs::write(d.join("bench.json"), json.to_string()).unwrap();
            d
        };
        let (a, b) = (bench("a", 14, 300.0), bench("b", 10, 600.0));
        let (o, log) = compare(&a, &b, &["--max-slowdown", "20", "--max-success-drop", "10"]);
        assert!(!o.status.success(), "{log}");
        // Twice as slow, but without per-episode values nothing is tested or crossed.
        assert!(log.contains("| m1m2-grid | planning | 14 -> 14 | 300 ms -> 600 ms | 450 ms -> 900 ms | 600 ms -> 1200 ms | 2.00x (+100%) | - | - | - | not tested |"), "{log}");
        assert!(log.contains("no significance test"), "{log}");
        assert!(!log.contains("CROSSED slowdown"), "{log}");
        assert!(log.contains("CROSSED success drop: m1m2-grid: 14/16 88% (64-97%) -> 10/16 62% (39-82%) (-25.0 pp, over 10 pp)"), "{log}");
        assert!(log.contains("Episodes not matched (no per-episode outcomes)"), "{log}");
    }

    #[test]
    fn what_cannot_be_compared_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run.mcap");
        write_run(&run, 2, |_| 8, &[]);
        let eval = dir.path().join("eval");
        write_eval(&eval, &[row("random", 1, 0, 0, 5.0, true)], "");
        let (o, log) = compare(&run, &eval, &[]);
        assert!(!o.status.success() && log.contains("is a recorded run and"), "{log}");
        assert!(log.contains("compare two recorded runs, two bench outputs or two eval outputs"), "{log}");
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let (o, log) = compare(&eval, &empty, &[]);
        assert!(!o.status.success() && log.contains("empty: a directory without bench.json"), "{log}");
        let (o, log) = compare(&run, &dir.path().join("missing.mcap"), &[]);
        assert!(!o.status.success() && log.contains("missing.mcap: no such file"), "{log}");
        let (o, log) = compare(&run, &run, &["--alpha", "2"]);
        assert!(!o.status.success() && log.contains("--alpha 2"), "{log}");
        let bad = dir.path().join("bad");
        write_eval(&bad, &[json!({"planner": "random", "success": true})], "");
        let (o, log) = compare(&bad, &eval, &[]);
        assert!(
            !o.status.success() && log.contains("episodes.jsonl:1: an eval row needs planner, seed"),
            "{log}"
        );
    }
}

/// Records `msg` under (episode, sequence, seed), captured at `capture` ms, its stage running
/// `start..end` ms (the synthetic runs of the profile and compare tests).
fn put_stamped<T: msgs::Message>(
    rec: &mut record::Recorder,
    msg: &mut T,
    (episode, sequence, seed): (u64, u64, u64),
    capture: u64,
    (start, end): (u64, u64),
) {
    const MS: u64 = 1_000_000;
    *msg.header_mut() = msgs::Header {
        stage_start_ns: start * MS,
        stage_end_ns: end * MS,
        ..msgs::Header::new(T::TOPIC, episode, sequence, seed, capture * MS)
    };
    rec.record(record::Message::encode(&*msg, end * MS)).unwrap();
}
