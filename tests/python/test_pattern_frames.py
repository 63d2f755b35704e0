"""`sltune patterns get --format frames` (issue 30, outputs other tools take): the K
patterns as projector frames at the rig's resolution, 8-bit grey PNGs whose column c
holds round(255 v) on every row (the X11 projector's own rule, core::ProjectorLevel),
with a frames.json that lists them."""

import json
import os
import subprocess

import numpy as np
from PIL import Image

from conftest import BUILD, sltune_cli

SLTUNE = os.path.join(BUILD, "bin", "sltune")


def test_frames_are_the_patterns_at_the_projectors_resolution(client, daemon, tmp_path):
    session = client.start("sim:board", num_patterns=3, iterations=2)
    session.wait(timeout=300)
    rig = client.rig("sim:board")
    values = np.array(json.loads(sltune_cli(daemon[0], "patterns", "get", session.id))["patterns"], dtype=np.float32)
    out = tmp_path / "frames"
    sltune_cli(daemon[0], "patterns", "get", session.id, "--format", "frames", "-o", str(out))
    manifest = json.loads((out / "frames.json").read_text())
    assert manifest["format"] == "sltune-pattern-frames" and manifest["num_patterns"] == 3
    assert (manifest["width"], manifest["height"], manifest["bits"]) == (rig.projector_columns, rig.projector_rows, 8)
    assert manifest["files"] == ["pattern_00.png", "pattern_01.png", "pattern_02.png"]
    for k, name in enumerate(manifest["files"]):
        frame = np.array(Image.open(out / name))
        assert frame.dtype == np.uint8 and frame.shape == (rig.projector_rows, rig.projector_columns)
        scaled = (np.clip(values[k], 0, 1) * np.float32(255)).astype(np.float64)  # the float product, as C++
        expected = np.floor(scaled + 0.5).astype(np.uint8)  # std::lround of a positive value
        assert (frame == expected[None, :]).all(), f"frame {k}"

    short = tmp_path / "short"
    sltune_cli(daemon[0], "patterns", "get", session.id, "--format", "frames", "--rows", "10", "-o", str(short))
    assert np.array(Image.open(short / "pattern_00.png")).shape == (10, rig.projector_columns)
    no_dir = subprocess.run([SLTUNE, "--server", daemon[0], "patterns", "get", session.id, "--format", "frames"],
                            capture_output=True, text=True, timeout=60)
    assert no_dir.returncode == 1 and "--format frames needs -o DIR" in no_dir.stderr
