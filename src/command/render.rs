//! `reorient render`: one scene and task drawn to a PNG panel.

use anyhow::Context;

use crate::cli::RenderArgs;

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    let panel = world::render_panel(&catalogue, &scene, args.task_index)?;
    panel.write_png(&args.out).with_context(|| "writing the panel")?;
    let task = scene.task(args.task_index)?;
    println!("{}: \"{}\" -> {}", args.out.display(), task.prompt, task.target_class);
    Ok(())
}
