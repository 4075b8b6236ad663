//! `reorient eval`: the paper's protocol in-process (the `evaluation` crate), with a progress
//! bar and the table printed; `--merge` joins the shards of a split run.

use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if let Some(ms) = args.budget_ms.filter(|ms| !(ms.is_finite() && *ms > 0.0)) {
        anyhow::bail!("--budget-ms {ms}: the planning budget must be a positive number of ms");
    }
    let written = match &args.merge {
        Some(dirs) => evaluation::merge(dirs, &args.out, args.budget_ms)?,
        None => {
            let planners = args.planners.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty());
            let dir = super::models_dir(&args.models);
            let run = evaluation::EvalRun {
                planners: planners.collect(),
                tasks: args.tasks,
                seeds: args.seeds,
                seed_base: args.seed_base,
                regime: args.regime,
                world: args.realism,
                shard: args.shard.unwrap_or(evaluation::Shard::WHOLE),
                threads: args
                    .threads
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
                    .max(1),
                out: &args.out,
                models: evaluation::ModelSettings { dir: &dir, threads: args.models.model_threads },
                sampler: args.sampler.settings(),
                sentences: args.sentences.as_deref(),
                budget_ms: args.budget_ms.unwrap_or(profile::DEFAULT_BUDGET_MS),
            };
            let bar = ProgressBar::hidden();
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed} (eta {eta}) {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let written = evaluation::run(&run, &|p| match p {
                evaluation::Progress::Start { todo } => {
                    bar.set_length(todo as u64);
                    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                }
                evaluation::Progress::Episode => bar.inc(1),
            });
            bar.finish_and_clear();
            written?
        }
    };
    super::print(&written.markdown)
}
