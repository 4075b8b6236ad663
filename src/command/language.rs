//! `reorient language`: the language benchmark (the `language` crate) over a pool of scenes,
//! with progress bars; writes `trials.jsonl` as it goes, then `language.md` and
//! `language.json`.

use std::io::Write;
use std::path::Path;

use ::language::bench::{self, Pool};
use ::scene::Scene;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use world::Catalogue;

use crate::cli::LanguageArgs;

/// The committed held-out set.
fn default_prompts() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/phrasings/heldout.toml")
}

fn bar(n: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what} {{elapsed}} (eta {{eta}})"))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

pub fn run(args: &LanguageArgs) -> anyhow::Result<()> {
    let prompts = args.prompts.clone().unwrap_or_else(default_prompts);
    let sentences = ::language::phrasings::parse(&prompts)?;
    // One run's trials, one line each as it is judged: a rerun into the same directory starts
    // the file afresh.
    let mut log = match &args.out {
        Some(out) => {
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("trials.jsonl");
            let file =
                std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            Some((std::io::LineWriter::new(file), path))
        }
        None => None,
    };
    let catalogue = Catalogue::builtin();
    let scenes = bar(args.scenes, "scenes");
    let pool: Vec<Scene> = (0..args.scenes as u64)
        .map(|k| {
            scenes.inc(1);
            let seed = args.seed_base + k;
            Scene::generate(&catalogue, seed).with_context(|| format!("generating scene {seed}"))
        })
        .collect::<anyhow::Result<_>>()?;
    scenes.finish_and_clear();
    let todo = bench::trials(&sentences, &pool, args.per_sentence, &catalogue);
    let dir = super::models_dir(&args.models);
    let manifest = models::Manifest::load(&dir).with_context(|| format!("models in {}", dir.display()))?;
    let mut sight = planner::Sight::open(&manifest, args.models.model_threads)?;
    let progress = bar(todo.len(), "sentences");
    let judged = bench::ask(&mut sight, &pool, &todo, (&catalogue, args.realism), &mut |line| {
        progress.inc(1);
        match &mut log {
            Some((log, _)) => writeln!(log, "{}", serde_json::to_string(line)?),
            None => Ok(()),
        }
    })
    .with_context(|| match &log {
        Some((_, path)) => format!("asking the sentences (trials in {})", path.display()),
        None => "asking the sentences".to_string(),
    })?;
    progress.finish_and_clear();
    let rows: Vec<_> = todo.iter().zip(judged).map(|(t, (v, ms))| (t, v, ms)).collect();
    let file =
        prompts.file_name().map_or(prompts.display().to_string(), |n| n.to_string_lossy().into_owned());
    let summary = bench::summarise(&rows, &file);
    let pool = Pool {
        sentences: sentences.len(),
        file,
        seed_base: args.seed_base,
        scenes: args.scenes,
        per_sentence: args.per_sentence,
    };
    let table = bench::markdown(&summary, &pool);
    super::print(&table)?;
    if let Some(out) = &args.out {
        std::fs::write(out.join("language.json"), serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("writing {}", out.join("language.json").display()))?;
        std::fs::write(out.join("language.md"), &table)
            .with_context(|| format!("writing {}", out.join("language.md").display()))?;
    }
    Ok(())
}
