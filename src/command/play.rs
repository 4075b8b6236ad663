//! `reorient play FILE --run NAME`: feeds a scene set's or a recorded run's camera inputs into
//! a running graph (one started with `reorient launch --no-camera`), as camera-replay would.

use std::time::Duration;

use ::replay::{Mode, Options, replay};
use anyhow::Context;
use graph::Process;

use crate::cli::PlayArgs;

pub fn run(args: &PlayArgs) -> anyhow::Result<()> {
    let recording = record::read(&args.file)?;
    let entries = record::entries_of(&recording)?;
    let mode = match (args.rate, args.speed) {
        (Some(hz), _) => Mode::Rate(positive(hz, "--rate")?),
        (None, Some(speed)) => Mode::Recorded(positive(speed, "--speed")?),
        (None, None) => Mode::LockStep,
    };
    let process = Process::standalone(&args.run, "play")
        .with_context(|| format!("joining run {:?} (is `reorient launch --no-camera` running?)", args.run))?;
    let mut first_episode = 1;
    loop {
        let opts = Options {
            mode,
            episodes: 0,
            repeat: 1,
            episode_timeout: Duration::from_millis(args.episode_timeout_ms),
            first_episode,
            wait_for_world: true,
            feed: Default::default(),
        };
        let s = replay(&process, &entries, &opts)?;
        println!(
            "play: {} episodes published from episode {}, {} outcomes, {} timed out {:?}, {} interrupted {:?}",
            s.published,
            first_episode,
            s.outcomes,
            s.timed_out.len(),
            s.timed_out,
            s.interrupted.len(),
            s.interrupted
        );
        first_episode += s.published;
        if s.terminated || !args.repeat {
            return Ok(());
        }
    }
}

fn positive(x: f64, what: &str) -> anyhow::Result<f64> {
    if x.is_finite() && x > 0.0 { Ok(x) } else { anyhow::bail!("{what} {x}: must be a positive number") }
}
