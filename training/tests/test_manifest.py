"""The manifest's training commit: a run's own models are not a change to what trained them."""

import subprocess
from pathlib import Path

from reorient_train.manifest import git_commit


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout.strip()


def test_the_models_directory_is_left_out_of_the_dirty_check(tmp_path):
    repo = tmp_path / "repo"
    (repo / "models").mkdir(parents=True)
    (repo / "code.py").write_text("x = 1\n")
    (repo / "models" / "m.onnx").write_bytes(b"old")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "start")
    head = _git(repo, "rev-parse", "HEAD")
    assert git_commit(repo, repo / "models") == head

    # The run writes its models: still the clean commit that trained them.
    (repo / "models" / "m.onnx").write_bytes(b"new")
    assert git_commit(repo, repo / "models") == head
    assert git_commit(repo) == head + "-dirty"

    # A change to the code is a dirty tree, models directory or not.
    (repo / "code.py").write_text("x = 2\n")
    assert git_commit(repo, repo / "models") == head + "-dirty"


def test_outside_git_the_commit_is_unknown(tmp_path):
    assert git_commit(tmp_path, tmp_path / "models") == "unknown"
