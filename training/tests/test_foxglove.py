"""A recorded run opens in Foxglove's own readers: every message of every view channel decodes.

`reorient launch` records a short run with its Foxglove views. The official Python `mcap` reader,
with `mcap-protobuf-support`'s decoder, decodes every protobuf message of the SDK's schemas from
the descriptor set in the file; every JSON message of our own schemas is validated against its
JSON Schema (a failed episode's outcome included, whose missing figures are null).

Runs the launched graph with the binaries `cargo test` built, so it belongs after the Rust tests,
as `scripts/test` orders them.
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

import jsonschema
import pytest
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from conftest import REPO_ROOT, find_reorient_bin

# Every view channel and its schema (record::views::View).
VIEWS = {
    "/camera/rgb": "foxglove.RawImage",
    "/camera/depth": "foxglove.RawImage",
    "/perception/heightmap": "foxglove.Grid",
    "/perception/mask": "foxglove.RawImage",
    "/grasps/pick": "foxglove.PointCloud",
    "/grasps/place": "foxglove.PointCloud",
    "/sampler/poses": "foxglove.PosesInFrame",
    "/outcome": "reorient.Outcome",
    "/tf": "foxglove.FrameTransform",
    "/scene": "foxglove.SceneUpdate",
    "/robot/motion_plan": "reorient.MotionPlan",
    "/robot/observation/rgb": "foxglove.RawImage",
}

# The demo set's first episodes include failed ones in the realistic world, so a failed outcome
# is among those validated (asserted below), and the third looks again after a release.
EPISODES = 4


class JsonDecoderFactory(McapDecoderFactory):
    """JSON channels' messages as Python values (mcap ships decoders for binary encodings only)."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    exe = find_reorient_bin()
    if exe is None:
        pytest.fail("reorient binary not found: set REORIENT_BIN or run `cargo build` in the repo root")
    out = tmp_path_factory.mktemp("foxglove") / "run.mcap"
    cmd = [str(exe), "launch", "--episodes", str(EPISODES), "--record", str(out)]
    r = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}"
    return out


def test_every_view_message_decodes_with_foxgloves_readers(run_file: Path) -> None:
    decoded: Counter[str] = Counter()
    outcomes = []
    validators: dict[int, jsonschema.protocols.Validator] = {}
    with open(run_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoderFactory()])
        for schema, channel, message, decoded_message in reader.iter_decoded_messages(
            topics=list(VIEWS), log_time_order=False
        ):
            assert schema is not None, channel.topic
            assert schema.name == VIEWS[channel.topic], channel.topic
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf", channel.topic
                # The decoder built the class from the file's descriptor set: the SDK's type.
                assert decoded_message.DESCRIPTOR.full_name == schema.name, channel.topic
                assert decoded_message.ByteSize() == len(message.data), channel.topic
            else:
                assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema"), channel.topic
                if schema.id not in validators:
                    js = json.loads(schema.data)
                    jsonschema.validators.validator_for(js).check_schema(js)
                    validators[schema.id] = jsonschema.validators.validator_for(js)(js)
                value = decoded_message
                validators[schema.id].validate(value)
                if channel.topic == "/outcome":
                    outcomes.append(value)
            decoded[channel.topic] += 1
    missing = set(VIEWS) - set(decoded)
    assert not missing, f"channels without a message: {sorted(missing)}; decoded {dict(decoded)}"
    assert len(outcomes) == EPISODES
    failed = [o for o in outcomes if not o["success"]]
    assert failed, f"no failed episode among {EPISODES}: the null figures go unchecked; pick more episodes"
    for o in failed:
        assert o["failure"], o


def test_an_image_is_its_pixels(run_file: Path) -> None:
    with open(run_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, image in reader.iter_decoded_messages(topics=["/camera/rgb"]):
            assert (image.width, image.height, image.encoding, image.step) == (320, 240, "rgb8", 960)
            assert len(image.data) == 320 * 240 * 3
            break
        else:
            pytest.fail("no /camera/rgb message")
