"""What a new user of the Python client reaches for (issue 33): the daemon's
defaults for a decoder left out, the package's dataclasses instead of protobuf
messages, enum names in any case with the package's own error, the calls the
CLI has (rig check, cost estimate), a watch with a timeout, a session as a
context manager, and files the CLI reads and writes (patterns, decoder, PLY)."""

import json
import os

import numpy as np
import pytest

import sltune
from conftest import sltune_cli


# ---- the decoder a call leaves out: the daemon's default, as the CLI's ----------------

def test_evaluate_and_decode_without_a_decoder_use_zncc5(client):
    result = client.evaluate("sim:board", "mps16", num_patterns=4)
    assert (result.decoder.kind, result.decoder.neighborhood) == ("zncc5", 5)
    named = client.evaluate("sim:board", "mps16", "zncc5", num_patterns=4)
    assert named.decoder.kind == result.decoder.kind
    assert 0 < result.metrics.exact <= 1

    rig = client.rig("sim:board")
    images = np.random.default_rng(1).random((4, 24, 32), dtype=np.float32)
    column = client.decode(images, "mps16", num_columns=rig.projector_columns)
    assert column.shape == (24, 32)


def test_evaluate_with_tuning_and_no_decoder_tunes_zncc_nn5(client):
    result = client.evaluate("sim:board", "mps16", num_patterns=4, tune_iterations=2)
    assert (result.decoder.kind, result.decoder.neighborhood) == ("zncc-nn5", 5)
    assert result.decoder.params.size > 0


def test_a_sessions_patterns_come_with_its_decoder(client):
    session = client.start("sim:board", num_patterns=2, iterations=3, decoder="zncc-nn3")
    session.wait(timeout=300)
    result = client.evaluate("sim:board", session)
    assert (result.decoder.kind, result.decoder.neighborhood) == ("zncc-nn3", 3)
    np.testing.assert_array_equal(result.decoder.params, session.decoder().params)


# ---- dataclasses, not protobuf messages -------------------------------------------------

def test_version_rigs_and_rig_are_the_packages_dataclasses(client):
    version = client.version()
    assert isinstance(version, sltune.VersionInfo) and version.api == "sltune.v1"
    assert version.version == sltune.__version__
    rigs = client.rigs()
    assert rigs and all(isinstance(rig, sltune.RigInfo) for rig in rigs)
    board = client.rig("sim:board")
    assert isinstance(board, sltune.RigInfo) and board.spec == "sim:board"
    assert board.state == "AVAILABLE" and board.simulated and board.projector_columns > 0
    # Every field of the message, under its own name (tuner.proto is their one home).
    assert {f.name for f in board.proto.DESCRIPTOR.fields} <= set(board.__dataclass_fields__)
    with pytest.raises(AttributeError):
        board.spec = "x"  # frozen
    found = client.discover_cameras()
    assert isinstance(found, sltune.RigDiscovery) and isinstance(found.rigs, tuple)
    assert all(isinstance(camera, sltune.DiscoveredCamera) for camera in found.cameras)


def test_check_rig_reports_what_the_cli_reports(client, daemon):
    report = client.check_rig("sim:board", measure_support=False, noise_frames=2)
    assert isinstance(report, sltune.RigCheckReport) and isinstance(report.rig, sltune.RigInfo)
    assert report.captures > 0 and report.contrast > 0 and not report.support_measured
    cli = json.loads(sltune_cli(daemon[0], "--json", "rig", "check", "sim:board", "--no-support", "--noise-frames",
                                "2"))
    assert cli["rig"]["spec"] == report.rig.spec and int(cli["captures"]) == report.captures


def test_estimate_cost_is_the_dry_run_and_checks_the_spec(client):
    report = client.estimate_cost("sim:board", preset="balanced", num_patterns=4)
    assert isinstance(report, sltune.CostReport) and isinstance(report.cost, sltune.CostEstimate)
    assert report.cost.captures == (report.cost.training_captures + report.cost.jacobian_captures
                                    + report.cost.ground_truth_captures) > 0
    assert report.resolved_spec.num_patterns == 4 and report.rig.spec == "sim:board"
    with pytest.raises(sltune.InvalidArgument, match="num_patterns"):
        client.estimate_cost("sim:board", num_patterns=99)
    assert not [s for s in client.sessions() if s.rig == "sim:board" and s.name == "estimate"]


def test_estimate_cost_checks_the_warm_start_as_start_does(client):
    with pytest.raises(sltune.InvalidArgument, match="they are K = 4 patterns, but spec.num_patterns is 6") as dry:
        client.estimate_cost("sim:board", num_patterns=6, warm_start="mps16")
    with pytest.raises(sltune.InvalidArgument) as real:
        client.start("sim:board", num_patterns=6, warm_start="mps16")
    assert dry.value.message == real.value.message
    fits = client.estimate_cost("sim:board", num_patterns=4, warm_start="mps16")
    assert fits.cost.captures == client.estimate_cost("sim:board", num_patterns=4).cost.captures


# ---- enum names as the CLI takes them -----------------------------------------------------

def test_states_and_the_optimizer_take_any_case_and_a_wrong_name_is_invalid_argument(client):
    session = client.start("sim:board", num_patterns=2, iterations=2, optimizer="Adam")
    assert session.info().proto.resolved_spec.optimizer == sltune.v1.tuner_pb2.OPTIMIZER_KIND_ADAM
    session.wait(timeout=300)
    finished = client.sessions(states=["finished", "STOPPED"])
    assert session.id in [s.id for s in finished]
    assert session.id in [s.id for s in client.sessions(states="Finished")]
    with pytest.raises(sltune.InvalidArgument, match=r"spec\.optimizer: 'sgd' is not one of rmsprop, adam"):
        client.start("sim:board", optimizer="sgd")
    with pytest.raises(sltune.InvalidArgument, match=r"states\[1\]: 'runing' is not one of created, .*running"):
        client.sessions(states=["running", "runing"])


# ---- watching and leaving --------------------------------------------------------------------

def test_watch_with_a_timeout_raises_deadline_exceeded_and_the_session_runs_on(client):
    session = client.start("sim:board", num_patterns=2, iterations=100000)
    try:
        with pytest.raises(sltune.DeadlineExceeded):
            for _ in session.watch(from_iteration=-1, timeout=1.0):
                pass
        assert session.info().state in ("RUNNING", "QUEUED")
    finally:
        session.stop()


def test_leaving_a_sessions_with_block_stops_it(client):
    with pytest.raises(KeyError):
        with client.start("sim:board", num_patterns=2, iterations=100000) as session:
            raise KeyError("the user's code failed")
    assert session.info().state == "STOPPED"
    with client.start("sim:board", num_patterns=2, iterations=2) as finished:
        finished.wait(timeout=300)
    assert finished.info().state == "FINISHED"  # an ended session is left as it is


def test_start_does_not_queue_unless_asked():
    import inspect
    assert inspect.signature(sltune.Client.start).parameters["wait_for_rig"].default is False


# ---- files the CLI reads and writes ---------------------------------------------------------

def test_patterns_files_go_both_ways_with_the_cli(client, daemon, tmp_path):
    session = client.start("sim:board", num_patterns=3, iterations=3)
    session.wait(timeout=300)
    written_by_cli = tmp_path / "cli.json"
    sltune_cli(daemon[0], "patterns", "get", session.id, "--format", "json", "-o", str(written_by_cli))
    patterns = session.patterns()
    np.testing.assert_array_equal(sltune.load_patterns(written_by_cli), patterns)

    written_by_python = tmp_path / "python.json"
    sltune.save_patterns(written_by_python, patterns, session_id=session.id, rig="sim:board")
    np.testing.assert_array_equal(sltune.load_patterns(written_by_python), patterns)
    assert json.loads(written_by_python.read_text())["session_id"] == session.id
    # The CLI reads it: what Evaluate projected is the file's values, bit for bit.
    out = sltune_cli(daemon[0], "--json", "eval", "--rig", "sim:board", "--patterns", str(written_by_python))
    projected = client.evaluate("sim:board", sltune.load_patterns(written_by_python)).patterns
    np.testing.assert_array_equal(projected, patterns)
    assert "exact" in out
    with pytest.raises(TypeError, match="unknown field 'sesion_id'"):
        sltune.save_patterns(tmp_path / "x.json", patterns, sesion_id="x")
    (tmp_path / "bad.json").write_text('{"format": "sltune-patterns", "num_patterns": 2, "num_columns": 3, '
                                       '"patterns": [[0, 1, 0]]}')
    with pytest.raises(ValueError, match="expected num_patterns x num_columns = 2 x 3"):
        sltune.load_patterns(tmp_path / "bad.json")


def test_a_saved_decoder_is_the_clis_file(client, daemon, tmp_path):
    session = client.start("sim:board", num_patterns=2, iterations=2, decoder="zncc-nn3")
    session.wait(timeout=300)
    decoder = session.decoder()
    decoder.save(tmp_path / "python.json")
    sltune_cli(daemon[0], "decoder", "get", session.id, "-o", str(tmp_path / "cli.json"))
    ours, theirs = (json.loads((tmp_path / name).read_text()) for name in ("python.json", "cli.json"))
    # The same fields and values; the floats' texts may differ in digits, not in value.
    np.testing.assert_array_equal(np.float32(ours.pop("params")), np.float32(theirs.pop("params")))
    assert ours == theirs
    loaded = sltune.Decoder.load(tmp_path / "cli.json")
    np.testing.assert_array_equal(loaded.params, decoder.params)
    assert loaded.kind == decoder.kind and loaded.layout == decoder.layout


@pytest.fixture(scope="module")
def calibrated(client, tmp_path_factory):
    calibration = client.calibrate("sim:calib", scripted_poses=[0, 1, 2, 3])
    path = tmp_path_factory.mktemp("calibration") / "calibration.json"
    calibration.save(path)
    return path


def test_save_ply_writes_the_clis_layout(client, daemon, calibrated, tmp_path):
    scan = client.scan("sim:calib", sltune.Calibration.load(calibrated), "mps16", num_patterns=4)
    assert scan.counts["points"] > 1000
    scan.save_ply(tmp_path / "python.ply")
    sltune_cli(daemon[0], "scan", "sim:calib", "--calibration", str(calibrated), "--code", "mps16",
               "--num-patterns", "4", "-o", str(tmp_path / "cli"))
    data = (tmp_path / "python.ply").read_bytes()
    cli = (tmp_path / "cli" / "cloud.ply").read_bytes()
    header, body = data.split(b"end_header\n", 1)
    cli_header = cli.split(b"end_header\n", 1)[0]
    # The same format line for line; only the vertex count differs (another capture's noise).
    strip = [line for line in header.split(b"\n") if not line.startswith(b"element vertex")]
    assert strip == [line for line in cli_header.split(b"\n") if not line.startswith(b"element vertex")]
    assert f"element vertex {len(scan.points)}".encode() in header
    assert b"property float nx" in header
    vertices = np.frombuffer(body, dtype=[("xyz", "<f4", 3), ("normal", "<f4", 3), ("rgb", "u1", 3)])
    np.testing.assert_array_equal(vertices["xyz"], scan.points)
    np.testing.assert_array_equal(vertices["normal"], scan.normals)
    lengths = np.linalg.norm(scan.normals, axis=1)
    assert (lengths[lengths > 0] > 0.99999).all() and (lengths > 0).any()  # the daemon's: unit, or none
    assert np.all(vertices["rgb"][:, 0] == vertices["rgb"][:, 2]) and vertices["rgb"].max() > 0


def test_to_open3d_needs_open3d(client, calibrated):
    scan = client.scan("sim:calib", sltune.Calibration.load(calibrated), "mps16", num_patterns=4)
    try:
        import open3d  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="to_open3d\\(\\) needs Open3D"):
            scan.to_open3d()
        return
    cloud = scan.to_open3d()
    assert len(cloud.points) == len(scan.points)
    assert cloud.has_normals() and np.array_equal(np.asarray(cloud.normals), scan.normals.astype(np.float64))


def test_the_package_is_typed():
    assert os.path.exists(os.path.join(os.path.dirname(sltune.__file__), "py.typed"))
