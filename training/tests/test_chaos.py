"""The chaos soak: `reorient soak` runs the launched graph under a seeded schedule of SIGKILLs and
SIGSTOP/SIGCONT pauses over its processes, the recorder and world included, with every core
busy, and checks every run's guarantees itself (each episode accounted for once, the recording
holding every message the launcher counted published, replay --verify identical, no shared
memory left). Here, on top: every run's file reads to its end with the official Python `mcap`
reader and holds as many lossless messages as the soak's table says were recorded.

Runs the launched graph with the binaries `cargo test` built, so it belongs after the Rust tests,
as `scripts/test` orders them.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import REPO_ROOT, find_reorient_bin

SEEDS = 3
EPISODES = 6


def test_the_chaos_soak_keeps_every_guarantee_and_its_files_read(tmp_path: Path) -> None:
    exe = find_reorient_bin()
    if exe is None:
        pytest.fail("reorient binary not found: set REORIENT_BIN or run `cargo build` in the repo root")
    cmd = [str(exe), "soak", "--seeds", str(SEEDS), "--episodes", str(EPISODES), "--out", str(tmp_path)]
    r = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=1500)
    text = r.stdout + r.stderr
    assert r.returncode == 0, f"{' '.join(cmd)} failed:\n{text}"
    assert "soak: every guarantee held" in text, text
    totals = re.search(r"soak: (\d+) runs, (\d+) episodes, (\d+) kills .*, (\d+) pauses, (\d+) restarts; "
                       r"(\d+) messages lost, (\d+) episodes told twice", text)
    assert totals, text
    runs, _episodes, kills, pauses, _restarts, lost, twice = map(int, totals.groups())
    assert (runs, lost, twice) == (SEEDS, 0, 0), text
    assert kills + pauses >= SEEDS, f"the schedule hardly touched the graph:\n{text}"

    # The table's rows: | seed | episodes | finished | interrupted | kills | pauses | restarts |
    # published | recorded | lost | told twice | replay --verify |
    rows = [line.split("|")[1:-1] for line in text.splitlines() if re.match(r"\| \d+ \| \d+ \|", line)]
    assert len(rows) == SEEDS, text
    for row in rows:
        seed, recorded = int(row[0]), int(row[8])
        lossless = 0
        with open(tmp_path / f"soak-{seed}.mcap", "rb") as f:
            # The whole file through the official reader: an error here is the failure under test.
            for _schema, channel, _message in make_reader(f).iter_messages():
                if channel.topic.startswith("reorient/"):
                    lossless += 1
        assert lossless == recorded, f"seed {seed}: {lossless} lossless messages, the soak says {recorded}"
