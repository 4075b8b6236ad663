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

TOTALS = re.compile(
    r"soak: (\d+) runs, \d+ episodes \(\d+ interrupted\), (\d+) kills \((.*?)\), (\d+) pauses \((.*?)\), "
    r"\d+ restarts; (\d+) messages lost, (\d+) episodes told twice"
)


def totals(text: str) -> tuple[int, int, int, int, int, str]:
    """runs, kills, pauses, messages lost, episodes told twice, and the pauses by process."""
    m = TOTALS.search(text)
    assert m, text
    runs, kills, _by, pauses, pauses_by, lost, twice = m.groups()
    return int(runs), int(kills), int(pauses), int(lost), int(twice), pauses_by


def soak(args: list[str], tmp_path: Path) -> str:
    exe = find_reorient_bin()
    if exe is None:
        pytest.fail("reorient binary not found: set REORIENT_BIN or run `cargo build` in the repo root")
    cmd = [str(exe), "soak", *args, "--out", str(tmp_path)]
    r = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=1500)
    text = r.stdout + r.stderr
    assert r.returncode == 0, f"{' '.join(cmd)} failed:\n{text}"
    assert "soak: every guarantee held" in text, text
    return text


def test_the_chaos_soak_keeps_every_guarantee_and_its_files_read(tmp_path: Path) -> None:
    text = soak(["--seeds", str(SEEDS), "--episodes", str(EPISODES)], tmp_path)
    runs, kills, pauses, lost, twice, pauses_by = totals(text)
    assert (runs, lost, twice) == (SEEDS, 0, 0), text
    assert "recorder" in pauses_by, f"the recorder was never paused:\n{text}"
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


def test_across_two_hosts_a_paused_bridge_costs_no_guarantee(tmp_path: Path) -> None:
    text = soak(["launch.two-hosts.toml", "--seeds", "1", "--episodes", "3"], tmp_path)
    runs, _kills, pauses, lost, twice, pauses_by = totals(text)
    assert (runs, lost, twice) == (1, 0, 0), text
    assert pauses >= 1 and "bridge-" in pauses_by, f"no bridge was paused:\n{text}"
    with open(tmp_path / "soak-1.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) > 0
