//! `reorient compare A B`: the `compare` crate's comparison printed (or as JSON), failing when
//! a threshold is crossed.

use crate::cli::CompareArgs;

pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    let options = ::compare::Options {
        max_slowdown: args.max_slowdown,
        min_slowdown_ms: args.min_slowdown_ms,
        alpha: args.alpha,
        max_success_drop: args.max_success_drop,
    };
    let c = ::compare::compare_paths(&args.a, &args.b, &options)?;
    if args.json {
        super::print(&(serde_json::to_string_pretty(&c)? + "\n"))?;
    } else {
        super::print(&::compare::report(&c))?;
    }
    let crossed = c.crossed_briefly();
    if !crossed.is_empty() {
        anyhow::bail!(
            "{} threshold{} crossed: {}",
            crossed.len(),
            if crossed.len() == 1 { "" } else { "s" },
            crossed.join(", ")
        );
    }
    Ok(())
}
