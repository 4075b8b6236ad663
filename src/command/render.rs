//! `reorient render`: one scene and task drawn to a PNG panel, optionally with the episode.

use anyhow::Context;

use crate::cli::RenderArgs;

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    let task = scene.task(args.task_index)?;
    let drawing = if args.episode {
        let mut planner = super::planner(&args.plan.planner, &args.plan.models, &args.plan.sampler)?;
        let mut eyes = super::eyes(&args.plan.planner, args.plan.regime, &args.plan.models)?;
        let o = super::run_episode(
            &catalogue,
            &scene,
            args.task_index,
            planner.as_mut(),
            args.episode_seed,
            args.plan.regime,
            eyes.as_mut(),
        )?;
        Some(world::EpisodeDrawing {
            reorientation: o.reorientation_pose,
            settled: o.settled_pose,
            final_pose: o.final_pose,
            success: o.success,
        })
    } else {
        None
    };
    let panel = world::render_panel(&catalogue, &scene, args.task_index, drawing.as_ref())?;
    panel.write_png(&args.out).with_context(|| "writing the panel")?;
    super::print(&format!("{}: \"{}\" -> {}\n", args.out.display(), task.prompt, task.target_class))
}
