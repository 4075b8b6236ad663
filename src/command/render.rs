//! `reorient render`: one scene and task drawn to a PNG panel, optionally with the episode.

use anyhow::Context;

use crate::cli::RenderArgs;

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    let task = scene.task(args.task_index)?;
    let drawing = if args.episode {
        let plan = &args.plan;
        let mut runner = super::runner(
            &plan.planner,
            &plan.models,
            &plan.sampler,
            (plan.regime, plan.realism),
            &catalogue,
        )?;
        let o = runner.run(&catalogue, &scene, args.task_index, args.episode_seed, plan.regime)?;
        Some(::scene::EpisodeDrawing {
            reorientation: o.reorientation_pose,
            settled: o.settled_pose,
            final_pose: o.final_pose,
            success: o.success,
        })
    } else {
        None
    };
    let conditions =
        ::scene::Conditions::draw(args.plan.realism, &catalogue, &scene, args.task_index, args.episode_seed)?;
    let panel = ::scene::render_panel(&catalogue, &scene, (args.task_index, &conditions), drawing.as_ref())?;
    panel.write_png(&args.out).with_context(|| "writing the panel")?;
    super::print(&format!("{}: \"{}\" -> {}\n", args.out.display(), task.prompt, task.target_class))
}
