"""A recording survives its recorder's death: `reorient launch` records a run, the recorder is
SIGKILLed mid-run, and the official Python `mcap` reader reads the file without error, holding
every episode that finished more than a second before the kill.

Runs the launched graph with the binaries `cargo test` built (the process binaries sit next to
`reorient`), so it belongs after the Rust tests, as `scripts/test` orders them.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import REPO_ROOT, find_reorient_bin

# One message of each per episode, and the robot's requests to the world (motion_plan; the
# answers, execution and observation, vary per episode).
TOPICS = ["rgbd_frame", "task_prompt", "scene_truth", "scene_task", "grasp_set", "pose_batch", "motion_plan", "outcome"]
ANSWERS = {"execution", "observation"}


def episode_of(data: bytes) -> int:
    # msgs::Header: schema u32, topic u32, episode u64, ...
    return struct.unpack_from("<Q", data, 8)[0]


def test_a_killed_recorder_leaves_a_file_the_mcap_reader_reads(tmp_path: Path) -> None:
    exe = find_reorient_bin()
    if exe is None:
        pytest.fail("reorient binary not found: set REORIENT_BIN or run `cargo build` in the repo root")
    for name in ("recorder", "camera-replay", "perception", "grasp", "sampler", "executor", "world"):
        if not (exe.parent / f"reorient-{name}").is_file():
            pytest.fail(f"reorient-{name} not found next to {exe}: run `cargo test` first")
    out = tmp_path / "run.mcap"
    launcher = subprocess.Popen(
        [str(exe), "launch", "--episodes", "8", "--record", str(out)],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    log: list[str] = []
    recorder_pid = None
    finished: list[int] = []
    killed_at = None
    try:
        assert launcher.stdout is not None
        for line in launcher.stdout:
            log.append(line)
            if line.startswith("launch: recorder started (pid "):
                recorder_pid = int(line.split("(pid ")[1].rstrip(")\n"))
            if line.startswith("episode ") and killed_at is None:
                finished.append(int(line.split()[1]))
                if len(finished) == 1:
                    # Past the recorder's one-second flush, then kill it mid-run.
                    time.sleep(1.5)
                    assert recorder_pid is not None, "".join(log)
                    os.kill(recorder_pid, signal.SIGKILL)
                    killed_at = time.monotonic()
        launcher.wait(timeout=300)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    text = "".join(log)
    assert killed_at is not None, f"episode 1 never finished:\n{text}"

    per_episode: dict[int, set[str]] = defaultdict(set)
    with open(out, "rb") as f:
        # The whole file through the official reader: an error here is the failure under test.
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic.startswith("reorient/"):
                per_episode[episode_of(message.data)].add(channel.topic.removeprefix("reorient/"))
    for episode in finished:
        seen = per_episode[episode]
        assert set(TOPICS) <= seen <= set(TOPICS) | ANSWERS, f"episode {episode}: {sorted(seen)}\n{text}"
