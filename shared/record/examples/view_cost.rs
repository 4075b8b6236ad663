//! What the Foxglove views of a recorded run cost: for each view, its messages and bytes per
//! episode, and the time to convert one message (the median of `REPEATS` conversions of every
//! message of its topic, on one thread, as the recorder's view thread converts them).
//!
//! `cargo run --release -p record --example view_cost -- RUN.mcap`
//!
//! The run is any recording (`reorient launch --record F`); its lossless messages are converted
//! again here, so the figures are this build's conversions of that run's messages.

use std::collections::BTreeMap;
use std::time::Instant;

use msgs::Topic;
use record::views::{View, Views};

/// Conversions of each message timed.
const REPEATS: usize = 5;

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1).ok_or_else(|| anyhow::anyhow!("usage: view_cost RUN.mcap"))?;
    let run = record::read(std::path::Path::new(&path))?;
    let episodes = run.finished_episodes().len().max(1);
    let file_bytes = std::fs::metadata(&path)?.len();

    // Per topic, the time of each conversion of each of its messages; per view, its bytes.
    let mut times: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    let mut bytes: BTreeMap<usize, (u64, u64)> = BTreeMap::new();
    let mut views = Views::new();
    for msg in &run.messages {
        if View::of(msg.topic).is_empty() {
            continue;
        }
        for repeat in 0..REPEATS {
            // A fresh converter for the /scene view would regenerate the scene every time; the
            // recorder's converter keeps the last scene, as this one does after the first.
            let start = Instant::now();
            let shown = views.convert(msg.topic, &msg.data)?;
            times.entry(msg.topic.index()).or_default().push(start.elapsed().as_secs_f64() * 1e3);
            if repeat == 0 {
                for (view, data) in shown {
                    let b = bytes.entry(view.index()).or_default();
                    b.0 += 1;
                    b.1 += data.len() as u64;
                }
            }
        }
    }

    println!(
        "{path}: {episodes} episodes, {:.0} kB per episode in all",
        file_bytes as f64 / 1e3 / episodes as f64
    );
    println!("| view | schema | encoding | messages / episode | kB / episode | kB / message |");
    println!("|---|---|---|---|---|---|");
    let mut view_total = 0;
    for view in View::ALL {
        let (n, b) = bytes.get(&view.index()).copied().unwrap_or_default();
        view_total += b;
        println!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} |",
            view.topic(),
            view.schema_name(),
            view.message_encoding(),
            n as f64 / episodes as f64,
            b as f64 / 1e3 / episodes as f64,
            if n == 0 { 0.0 } else { b as f64 / 1e3 / n as f64 },
        );
    }
    println!("views: {:.0} kB per episode (before compression)", view_total as f64 / 1e3 / episodes as f64);
    println!("| topic | conversions | ms per message, p50 | p90 |");
    println!("|---|---|---|---|");
    for topic in Topic::ALL {
        let Some(t) = times.get_mut(&topic.index()) else { continue };
        t.sort_by(f64::total_cmp);
        let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize];
        println!("| {} | {} | {:.3} | {:.3} |", topic.service_name(), t.len(), at(0.5), at(0.9));
    }
    Ok(())
}
