//! A committed run summarised again: its `episodes.jsonl` (two planners, six tasks, two seeds,
//! the belief regime) gives the committed `table.json` byte for byte, and `table.md` from it
//! and the committed `settings.json`. The fixture was written by `reorient eval` when results
//! were untyped JSON, so the typed rows and tables serialise as those did.

use std::path::Path;

use evaluation::{EpisodeRow, RunSettings, Setting, markdown, read_log, summarise};

fn fixture(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eval").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_committed_episodes_give_the_committed_table() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eval");
    let logged = read_log(&dir.join("episodes.jsonl"));
    assert_eq!(logged.len(), 24);
    // Each row reads and writes back as the line it came from.
    for l in &logged {
        assert_eq!(serde_json::to_string(&l.row).expect("a row serialises"), l.line);
    }
    let rows: Vec<EpisodeRow> = logged.into_iter().map(|l| l.row).collect();
    let record: RunSettings = serde_json::from_str(&fixture("settings.json")).expect("settings.json");
    // The settings the run drew (the generator's balanced choice over scenes from 100000).
    let catalogue = world::Catalogue::builtin();
    let settings: Vec<Setting> =
        evaluation::balanced_settings(&catalogue, record.seed_base, record.tasks).expect("settings");
    let table = summarise((&record.regime, &record.world, 1000.0), &record.planners, &settings, &rows);
    let json = serde_json::to_string_pretty(&table).expect("table serialises") + "\n";
    assert_eq!(json, fixture("table.json"));
    assert_eq!(markdown(&table, &record), fixture("table.md"));
}
