//! `reorient scene`: a generated scene as JSON.

use crate::cli::SceneArgs;

pub fn run(args: &SceneArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    // JSON is the only output format; `--json` is accepted so scripts can say what they expect.
    let _ = args.json;
    println!("{}", serde_json::to_string_pretty(&scene.to_json())?);
    Ok(())
}
