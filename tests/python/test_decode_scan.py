"""Arrays through the daemon: Evaluate's maps, Decode of captured images, a
calibration and a scan (NaN marks undecided pixels and missing points)."""

import numpy as np
import pytest

import sltune

RIG = "sim:calib"


@pytest.fixture(scope="module")
def calibration(client):
    return client.calibrate(RIG, scripted_poses=[0, 1, 2, 3])


@pytest.fixture(scope="module")
def scan(client, calibration):
    return client.scan(RIG, calibration, "mps16", "zncc5", num_patterns=4, return_images=True, return_truth=True)


def test_calibration_of_the_virtual_rig(calibration):
    assert calibration.poses_used == 4 and calibration.corners_used == 4 * 9 * 6
    assert 0 < calibration.camera_rms_px < 0.3 and 0 < calibration.projector_rms_px < 0.3
    assert 0.05 < calibration.baseline_m < 0.5
    assert '"camera"' in calibration.json


def test_scan_arrays_and_counts(client, scan):
    rig = client.rig(RIG)
    shape = (rig.camera_height, rig.camera_width)
    assert scan.depth.shape == shape and scan.column.shape == shape and scan.intensity.shape == shape
    assert scan.images.shape == (4,) + shape and scan.images.dtype in (np.uint8, np.uint16)
    counts = scan.counts
    assert counts["pixels"] == shape[0] * shape[1]
    assert counts["points"] == len(scan.points) == np.count_nonzero(np.isfinite(scan.depth)) > 1000
    assert sum(v for k, v in counts.items() if k != "pixels") == counts["pixels"]
    # The lit check: no point where the simulator has no truth (shadows, outside the projector).
    assert counts["unlit"] > 0
    assert np.count_nonzero(np.isfinite(scan.depth) & ~np.isfinite(scan.truth_depth)) == 0
    y, x = np.divmod(scan.point_pixels, shape[1])
    np.testing.assert_array_equal(scan.points[:, 2], scan.depth[y, x])
    both = np.isfinite(scan.depth) & np.isfinite(scan.truth_depth)
    # K = 4 of a classic code decodes few pixels exactly here (docs/scanning.md has
    # what tuned patterns buy); the arrays must still line up with the truth's.
    assert abs(np.median(scan.depth[both]) / np.median(scan.truth_depth[both]) - 1) < 0.2
    assert scan.intrinsics["width"] == shape[1] and scan.intrinsics["fx"] > 0


def test_decode_of_the_daemons_captures_gives_the_scans_columns(client, scan):
    """The scan's own K captures, uploaded again: the same columns, bit for bit."""
    rig = client.rig(RIG)
    assert scan.black is not None and scan.white is not None  # the lit check's frames
    kwargs = dict(num_columns=rig.projector_columns, bit_depth=scan.bit_depth, black=scan.black, white=scan.white)
    subcolumn = client.decode(scan.images, "mps16", "zncc5", subcolumn=True, **kwargs)
    np.testing.assert_array_equal(subcolumn, scan.column)  # NaN where undecided, in both
    column = client.decode(scan.images, "mps16", "zncc5", **kwargs)
    assert column.dtype == np.float32 and column.shape == scan.column.shape
    decided = np.isfinite(column)
    assert np.array_equal(decided, np.isfinite(scan.column))
    assert np.all(column[decided] == np.round(column[decided]))
    assert np.max(np.abs(column[decided] - scan.column[decided])) <= 1.0


def test_decode_agrees_with_evaluates_disparity(client, scan):
    """Evaluate's disparity map (d - x) plus x is the column Decode finds in
    another capture of the same scene (noise differs between captures)."""
    rig = client.rig(RIG)
    result = client.evaluate(RIG, "mps16", "zncc5", num_patterns=4, return_maps=True)
    assert result.truth == "simulator" and result.patterns.shape == (4, rig.projector_columns)
    assert result.error.shape == result.disparity.shape == scan.column.shape
    assert 0 < result.metrics.exact <= 1
    evaluated = result.disparity + np.arange(rig.camera_width, dtype=np.float32)[None, :]
    decoded = client.decode(scan.images, result.patterns, "zncc5", bit_depth=scan.bit_depth)
    both = np.isfinite(evaluated) & np.isfinite(decoded)
    assert both.sum() > 1000
    assert np.mean(np.abs(evaluated[both] - decoded[both]) <= 1) > 0.95


def test_decode_refuses_a_wrong_stack(client):
    with pytest.raises(ValueError, match=r"\(K, H, W\)"):
        client.decode(np.zeros((4, 4), np.uint8), "mps16", num_columns=64)
    with pytest.raises(sltune.InvalidArgument):
        client.decode(np.zeros((3, 8, 8), np.uint8), np.full((4, 64), 0.5, np.float32))


def test_interactive_calibrate_prompts_keeps_refuses_and_counts_the_poses(daemon, tmp_path):
    """`sltune calibrate` without scripted poses: a pose per Enter until q. The board stands
    still (--live: the virtual rig's scene as it is), so the second pose adds nothing and is
    refused; one kept pose is too few, and the error says how many were kept."""
    import os
    import subprocess
    from conftest import BUILD
    result = subprocess.run([os.path.join(BUILD, "bin", "sltune"), "--server", daemon[0], "calibrate", RIG, "--live",
                             "-o", str(tmp_path / "c.json")],
                            input="\n\nq\n", capture_output=True, text=True, timeout=300)
    assert result.returncode == 4, result.stdout + result.stderr
    assert "0 poses kept. Move the board" in result.stderr and "1 poses kept. Move the board" in result.stderr, \
        result.stderr
    assert result.stderr.count("Move the board, press Enter; q to finish") == 3, result.stderr  # and once before q
    poses = [line for line in result.stdout.splitlines() if line.startswith("pose ")]
    assert len(poses) == 2 and poses[0].endswith(": kept") and ": refused (" in poses[1], result.stdout
    assert poses[0].startswith("pose 1: ") and poses[1].startswith("pose 2: "), poses  # counted, not "1/1" each
    assert "1 poses kept: a calibration needs at least 3" in result.stderr, result.stderr
    assert not (tmp_path / "c.json").exists()


def test_gray_phase_shift_is_decoded_by_its_phase_and_checked_against_its_neighbours(client, calibration):
    """gray-ps at its own K takes its own decoder by default; the neighbourhood check
    refuses columns (counted inconsistent) and can be turned off or loosened."""
    checked = client.scan("sim:objects", calibration, "gray-ps", return_truth=True)
    assert checked.counts["inconsistent"] > 0 and checked.max_column_jump > 1.0
    assert sum(v for k, v in checked.counts.items() if k != "pixels") == checked.counts["pixels"]
    unchecked = client.scan("sim:objects", calibration, "gray-ps", consistency={"disabled": True})
    assert unchecked.counts["inconsistent"] == 0 and unchecked.max_column_jump == 0
    assert unchecked.counts["points"] > checked.counts["points"]
    loose = client.scan("sim:objects", calibration, "gray-ps", consistency={"max_jump": 1000})
    assert loose.max_column_jump == 1000 and loose.counts["inconsistent"] < checked.counts["inconsistent"]
    # Its phase is its sub-column: most points within 0.5 % of the true depth, none in shadow.
    both = np.isfinite(checked.depth) & np.isfinite(checked.truth_depth)
    assert np.mean(np.abs(checked.depth[both] - checked.truth_depth[both]) <= 0.005 * checked.truth_depth[both]) > 0.9
    assert np.count_nonzero(np.isfinite(checked.depth) & ~np.isfinite(checked.truth_depth)) == 0
    with pytest.raises(sltune.SltuneError, match="needs patterns.code gray or gray-ps"):
        client.scan("sim:objects", calibration, "hamiltonian", "own", num_patterns=4)
