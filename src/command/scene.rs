//! `reorient scene`: a generated scene, as JSON or as a short summary.

use std::fmt::Write;

use crate::cli::SceneArgs;

pub fn run(args: &SceneArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    if args.json {
        return super::print(&format!("{}\n", serde_json::to_string_pretty(&scene.to_json())?));
    }
    let mut out = String::new();
    writeln!(
        out,
        "scene {} (pile attempt {}, {} physics steps)",
        scene.seed, scene.pile_attempt, scene.pile_report.steps
    )?;
    for (i, o) in scene.objects.iter().enumerate() {
        let p = o.pose.translation;
        writeln!(
            out,
            "  object {i}: {:<22} at ({:.3}, {:.3}, {:.3})  {:>5.1}% visible",
            o.class.ycb_id(),
            p.x,
            p.y,
            p.z,
            100.0 * scene.visible[i]
        )?;
    }
    for o in &scene.shelf_objects {
        writeln!(out, "  on the shelf: {}", o.class.ycb_id())?;
    }
    for (i, t) in scene.tasks.iter().enumerate() {
        writeln!(
            out,
            "  task {i}: \"{}\" -> object {} ({}), {} shelf, facing {}",
            t.prompt, t.target_index, t.target_class, t.level, t.face
        )?;
    }
    super::print(&out)
}
