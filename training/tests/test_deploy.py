"""The cluster manifests (deploy/kubernetes/) against Kubernetes' OpenAPI schema, strictly (an
unknown or misspelt field is an error), and the parts they split a run into agree with each
other. The Slurm job scripts beside them run on a real Slurm in scripts/slurm-check."""

import copy
import re

import kubernetes_validate
import pytest
import yaml

from conftest import REPO_ROOT

KUBERNETES = "1.37.0"
MANIFESTS = sorted((REPO_ROOT / "deploy" / "kubernetes").glob("*.yaml"))


def resources():
    return [(path.name, doc) for path in MANIFESTS for doc in yaml.safe_load_all(path.read_text()) if doc]


def test_every_manifest_is_valid_for_the_schema():
    found = resources()
    assert {name for name, _ in found} == {
        "datagen-job.yaml", "eval-job.yaml", "eval-merge-job.yaml", "results-volume.yaml"}
    for name, doc in found:
        kubernetes_validate.validate(doc, KUBERNETES, strict=True)


def test_a_misspelt_field_is_refused():
    job = copy.deepcopy(dict(resources())["eval-job.yaml"])
    job["spec"]["completionsMode"] = job["spec"].pop("completionMode")
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(job, KUBERNETES, strict=True)
    job = copy.deepcopy(dict(resources())["eval-job.yaml"])
    job["spec"]["completions"] = "8"
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(job, KUBERNETES, strict=True)


def command(job):
    return " ".join(job["spec"]["template"]["spec"]["containers"][0]["args"])


def test_the_parts_cover_the_run_once():
    docs = dict(resources())
    for name in ("datagen-job.yaml", "eval-job.yaml"):
        spec = docs[name]["spec"]
        parts = spec["completions"]
        assert spec["completionMode"] == "Indexed"
        # Completion indices are 0-based, parts 1-based: index i runs part i + 1 of N.
        shard = re.search(r"--shard \$\(\(JOB_COMPLETION_INDEX \+ 1\)\)/(\d+)", command(docs[name]))
        assert shard and int(shard.group(1)) == parts, name
    merge = re.search(r"seq -s, -f (\S+)shard-%g 1 (\d+)", command(docs["eval-merge-job.yaml"]))
    assert merge and int(merge.group(2)) == docs["eval-job.yaml"]["spec"]["completions"]
    assert f"--out {merge.group(1)}shard-$((JOB_COMPLETION_INDEX + 1))" in command(docs["eval-job.yaml"])
    claims = {v["persistentVolumeClaim"]["claimName"] for _, d in resources() if d["kind"] == "Job"
              for v in d["spec"]["template"]["spec"]["volumes"]}
    assert claims == {docs["results-volume.yaml"]["metadata"]["name"]}
