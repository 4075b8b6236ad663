//! `reorient datagen`: shards of labelled scenes, in parallel, resumable, with a summary.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use datagen::{DatasetSpec, SHARD_SCENES, finished_shard, generate_shard};
use dataset::{DATASET_VERSION, ShardMeta};
use indicatif::{ProgressBar, ProgressStyle};
use simworld::label::LabelParams;
use world::Catalogue;

use crate::cli::DatagenArgs;
use evaluation::Shard;

pub fn run(args: &DatagenArgs) -> anyhow::Result<()> {
    if args.scenes == 0 {
        anyhow::bail!("--scenes 0: a data set needs at least one scene");
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let spec = DatasetSpec {
        scenes: args.scenes,
        seed_base: args.seed_base,
        label: LabelParams {
            candidates: args.candidates,
            execute_every: args.execute_every,
            realism: args.realism,
        },
    };
    let part = args.shard.unwrap_or(Shard::WHOLE);
    let mine: Vec<usize> = (0..spec.shard_count()).filter(|&k| part.owns(k)).collect();
    let mut done = Vec::new();
    let mut todo = Vec::new();
    for &k in &mine {
        match finished_shard(&args.out, k, &spec)? {
            Some(meta) => done.push(meta),
            None => todo.push(k),
        }
    }
    let scenes_todo: u64 = todo
        .iter()
        .map(|&k| {
            let [a, b] = spec.seeds(k);
            b - a
        })
        .sum();
    eprintln!(
        "datagen: {} scenes in {} shards of {SHARD_SCENES}; this run: part {part} ({} shards), {} finished already, {} to do ({scenes_todo} scenes)",
        spec.scenes,
        spec.shard_count(),
        mine.len(),
        done.len(),
        todo.len()
    );
    let bar = ProgressBar::new(scenes_todo);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} scenes  {elapsed_precise} elapsed, eta {eta}  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let catalogue = Catalogue::builtin();
    let threads =
        args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let start = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..threads.min(todo.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&k) = todo.get(i) else { break };
                    let r = generate_shard(&catalogue, &args.out, k, &spec, &|| bar.inc(1));
                    if let Ok(m) = &r {
                        bar.set_message(format!("shard {k}: M1+ {}/{}", m.m1_positive, m.candidates));
                    }
                    if let Ok(mut guard) = results.lock() {
                        guard.push((k, r));
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let elapsed = start.elapsed().as_secs_f64();
    let mut results = results.into_inner().map_err(|_| anyhow::anyhow!("a worker thread panicked"))?;
    results.sort_by_key(|(k, _)| *k);
    let mut generated = 0;
    for (k, r) in results {
        let meta = r.with_context(|| format!("shard {k}"))?;
        generated += meta.candidates;
        done.push(meta);
    }
    done.sort_by_key(|m| m.shard);
    write_index(args, &spec)?;
    super::print(&summary(&done, generated, elapsed))
}

/// `index.json`: every finished shard in the directory (all machines' shards, not only this
/// run's), so a reader needs only this file. Parts of one data set run side by side (a job
/// array's tasks) and each ends by writing the index: the directory is read and the index
/// replaced under one lock, so the last part to finish writes it whole, and a reader never
/// sees half a file.
fn write_index(args: &DatagenArgs, spec: &DatasetSpec) -> anyhow::Result<()> {
    let lock_path = args.out.join("index.lock");
    let lock =
        std::fs::File::create(&lock_path).with_context(|| format!("creating {}", lock_path.display()))?;
    lock.lock().with_context(|| format!("locking {}", lock_path.display()))?;
    let mut shards = Vec::new();
    for k in 0..spec.shard_count() {
        let (_, json) = datagen::shard_paths(&args.out, k);
        if json.exists() {
            shards.push(ShardMeta::read(&json)?);
        }
    }
    let index = serde_json::json!({
        "version": DATASET_VERSION,
        "scenes": spec.scenes,
        "seed_base": spec.seed_base,
        "shard_scenes": SHARD_SCENES,
        "shard_count": spec.shard_count(),
        "candidates_per_scene": spec.label.candidates,
        "execute_every": spec.label.execute_every,
        "world": spec.label.realism.name(),
        "complete": shards.len() == spec.shard_count(),
        "shards": shards.iter().map(|m| serde_json::json!({
            "shard": m.shard,
            "file": format!("{}.npz", dataset::shard_file_stem(m.shard)),
            "seeds": m.seeds,
            "scenes": m.scenes,
            "candidates": m.candidates,
        })).collect::<Vec<_>>(),
    });
    let path = args.out.join("index.json");
    let tmp = args.out.join("index.json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(&index)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

fn summary(shards: &[ShardMeta], generated: usize, elapsed: f64) -> String {
    let sum = |f: fn(&ShardMeta) -> usize| shards.iter().map(f).sum::<usize>();
    let (scenes, cands) = (sum(|m| m.scenes), sum(|m| m.candidates));
    let pct = |a: usize, b: usize| {
        if b == 0 { "-".to_string() } else { format!("{:.1}%", 100.0 * a as f64 / b as f64) }
    };
    let rate = if elapsed > 0.0 { generated as f64 / elapsed } else { 0.0 };
    let mut t = String::new();
    t += "| shards | scenes | candidates | M1 positive | M2 positive | ReorientBot pickable | ReorientBot reorientable | executed | M1 agrees with execution | M2 agrees (where reached) | this run |\n";
    t += "|---|---|---|---|---|---|---|---|---|---|---|\n";
    t += &format!(
        "| {} | {scenes} | {cands} | {} | {} | {} | {} | {} | {} | {} | {generated} candidates in {elapsed:.1} s ({rate:.1}/s) |\n",
        shards.len(),
        pct(sum(|m| m.m1_positive), cands),
        pct(sum(|m| m.m2_positive), cands),
        pct(sum(|m| m.rb_pickable), cands),
        pct(sum(|m| m.rb_reorientable), cands),
        sum(|m| m.executed),
        pct(sum(|m| m.m1_agree), sum(|m| m.executed)),
        pct(sum(|m| m.m2_agree), sum(|m| m.m2_compared)),
    );
    t
}
