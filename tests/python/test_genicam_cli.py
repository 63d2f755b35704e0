"""`sltune calibrate` and `sltune scan` through a daemon and the GigE Vision stack (issue 29):
the rig is a GenICam camera (Aravis's fake GigE Vision camera, GVCP and GVSP on
loopback) in a projector-camera rig whose frames come from the virtual rig, served
as a remote agent (tests/devices/genicam_agent). The calibration is the interactive
one a user runs at a real rig: the test moves the board (the agent's "pose N") and
presses Enter for each pose. The scan is compared with the same scan on the virtual
rig directly."""

import json
import os
import subprocess

import numpy as np
import pytest

from conftest import BUILD, sltune_cli

AGENT = os.path.join(BUILD, "bin", "sltune_genicam_test_agent")
SLTUNE = os.path.join(BUILD, "bin", "sltune")

pytestmark = pytest.mark.skipif(not os.path.exists(AGENT),
                                reason="built without the GenICam backend (SLTUNE_WITH_GENICAM=OFF)")


class Agent:
    """The test agent serving SCENE through the GigE Vision stack."""

    def __init__(self, scene, log_path):
        self.log = open(log_path, "w")
        self.process = subprocess.Popen([AGENT, scene], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=self.log, text=True, bufsize=1)
        line = self.process.stdout.readline()
        assert line.startswith("listening on "), f"the agent did not start: {line!r}"
        self.rig = f"remote:{line.split()[-1]}?insecure_loopback=1"

    def move_board(self, pose):
        self.process.stdin.write(f"pose {pose}\n")
        self.process.stdin.flush()
        assert self.process.stdout.readline().strip() == f"pose {pose}"

    def stop(self):
        self.process.stdin.close()
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.log.close()


@pytest.fixture(scope="module")
def calibrated(daemon, tmp_path_factory):
    """A calibration through the GigE Vision stack: 10 poses moved by hand, Enter each
    (once for the module: both tests use it)."""
    tmp_path = tmp_path_factory.mktemp("genicam-calibration")
    agent = Agent("sim:calib", tmp_path / "calib-agent.log")
    output = tmp_path / "calibration.json"
    cli = subprocess.Popen([SLTUNE, "--server", daemon[0], "calibrate", agent.rig, "-o", str(output)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)
    lines = []
    try:
        for pose in range(10):
            agent.move_board(pose)
            cli.stdin.write("\n")
            cli.stdin.flush()
            line = cli.stdout.readline()
            while line and not line.startswith("pose "):  # "calibrating ..." once three poses are kept
                line = cli.stdout.readline()
            assert line.startswith(f"pose {pose + 1}: "), line  # numbered as the user counts them
            lines.append(line.strip())
        cli.stdin.write("q\n")
        cli.stdin.flush()
        out, err = cli.communicate(timeout=300)
    finally:
        if cli.poll() is None:
            cli.kill()
        agent.stop()
    assert cli.returncode == 0, err
    return output, lines, out


def test_an_interactive_calibration_through_gige_vision_finds_the_rigs_geometry(calibrated):
    output, lines, _ = calibrated
    assert all("54/54 corners" in line for line in lines), lines
    kept = [line for line in lines if line.endswith(": kept")]
    assert len(kept) >= 8, lines  # a live pose that adds under 5 % is refused
    calibration = json.loads(output.read_text())
    camera, projector = calibration["camera"], calibration["projector"]
    # sim:calib's truth: camera fx = fy = 600, projector 850, baseline 120 mm.
    assert abs(camera["fx"] - 600) < 0.005 * 600, camera
    assert abs(projector["fx"] - 850) < 0.005 * 850, projector
    baseline_m = calibration["baseline_m"]
    print(f"through GigE Vision: {len(kept)} of 10 poses kept, camera fx {camera['fx']:.2f}, projector fx "
          f"{projector['fx']:.2f}, baseline {1e3 * baseline_m:.2f} mm")
    assert abs(baseline_m - 0.120) < 0.0005, calibration["T"]


def test_a_scan_through_gige_vision_matches_the_scan_on_the_virtual_rig(daemon, calibrated, tmp_path):
    output, _, _ = calibrated
    agent = Agent("sim:objects", tmp_path / "objects-agent.log")
    try:
        through = tmp_path / "through"
        sltune_cli(daemon[0], "scan", agent.rig, "--calibration", str(output), "--code", "gray", "-o", str(through))
    finally:
        agent.stop()
    direct = tmp_path / "direct"
    sltune_cli(daemon[0], "scan", "sim:objects", "--calibration", str(output), "--code", "gray", "-o", str(direct))
    a, b = np.load(direct / "depth.npy"), np.load(through / "depth.npy")
    assert a.shape == b.shape
    both = np.isfinite(a) & np.isfinite(b)
    either = np.isfinite(a) ^ np.isfinite(b)
    assert both.sum() > 200000
    assert either.sum() < 0.02 * both.sum(), (either.sum(), both.sum())
    median = float(np.median(np.abs(a[both] - b[both])))
    print(f"scan: {both.sum()} points in both, {either.sum()} in one only, median depth difference "
          f"{1e3 * median:.3f} mm")
    assert median < 0.0005  # metres: the same depth up to camera noise
    for folder in (direct, through):
        assert (folder / "cloud.ply").stat().st_size > 0
