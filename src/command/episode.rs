//! `reorient episode`: one task run in physics with a planner.

use crate::cli::EpisodeArgs;

pub fn run(args: &EpisodeArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let plan = &args.plan;
    let mut runner =
        super::runner(&plan.planner, &plan.models, &plan.sampler, (plan.regime, plan.realism), &catalogue)?;
    let scene = super::scene(&args.world, &catalogue)?;
    let outcome = runner.run(&catalogue, &scene, args.task_index, args.episode_seed, plan.regime)?;
    if args.json {
        return super::print(&format!("{}\n", serde_json::to_string_pretty(&outcome.to_json())?));
    }
    let task = scene.task(args.task_index)?;
    let stages = outcome
        .stages
        .map(|s| {
            format!(
                " (perception {:.0}, grasps {:.0}, sampling {:.0}, motion planning {:.0})",
                s.perception_ms,
                s.grasps_ms,
                s.sampling_ms,
                outcome.times.ik_ms + outcome.times.rrt_ms
            )
        })
        .unwrap_or_default();
    // Every planner that checks its candidates foresees their drops, learned or not.
    let foresight = match outcome.times.foresight_drops {
        0 => String::new(),
        n => format!(", foresight {:.0} ms in {n} drops", outcome.times.foresight_ms),
    };
    let note = outcome.planner_note.as_ref().map(|n| format!("\n  planner: {n}")).unwrap_or_default();
    // The oracle resets between its reorientations; only a pick-up from a settle is news.
    let again = outcome
        .replanning_ms
        .map(|ms| {
            format!(
                "\n  picked up again from a settle: {} reorientations, replanned in {ms:.0} ms",
                outcome.reorientations
            )
        })
        .unwrap_or_default();
    super::print(&format!(
        "scene {} task {} \"{}\": {} ({}{}), planning {} ms{stages}{foresight}, total {:.0} ms{again}{note}\n",
        outcome.seed,
        outcome.task_index,
        task.prompt,
        if outcome.success { "success" } else { "failure" },
        if outcome.needs_reorientation { "reoriented" } else { "direct" },
        outcome.failure.map(|f| format!(", {f}")).unwrap_or_default(),
        outcome.planning_ms.map(|t| format!("{t:.0}")).unwrap_or_else(|| "-".into()),
        outcome.total_ms,
    ))
}
