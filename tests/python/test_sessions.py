"""A real session through the Python client: started, watched to FINISHED,
its patterns and decoder fetched, compared with what the CLI writes."""

import os

import numpy as np
import pytest

import sltune
from conftest import sltune_cli

ITERATIONS = 40


def test_a_session_is_watched_to_finished_and_its_patterns_equal_the_clis_npy(client, daemon, tmp_path):
    session = client.start("sim:board", name="py-test", iterations=ITERATIONS, eval_interval=20, seed=7)
    events = list(session.watch(from_iteration=0, max_rate=0))

    iterations = [e.iteration for e in events if isinstance(e, sltune.IterationEvent)]
    assert iterations == list(range(ITERATIONS)), "every iteration, once, in order"
    states = [e.state for e in events if isinstance(e, sltune.StateEvent)]
    assert states[-1] == "FINISHED" and "RUNNING" in states
    assert isinstance(events[-1], sltune.StateEvent), "the stream ends with the final state"
    metrics = [e for e in events if isinstance(e, sltune.MetricsEvent)]
    assert [m.iteration for m in metrics] == [0, 20, ITERATIONS - 1]
    assert all(0 <= m.metrics.exact <= 1 and m.metrics.valid_pixels > 0 for m in metrics)
    assert any(isinstance(e, sltune.CheckpointEvent) for e in events)
    sequences = [e.sequence for e in events]
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)

    # The ETA is the daemon's (IterationEvent.eta_s): known once iterations have run,
    # 0 after the last one.
    eta = {e.iteration: e.eta_s for e in events if isinstance(e, sltune.IterationEvent)}
    assert all(eta[i] > 0 for i in range(5, ITERATIONS - 1)), eta
    assert eta[ITERATIONS - 1] == 0

    info = session.wait(timeout=60)
    assert info.state == "FINISHED" and info.iteration == ITERATIONS and info.ended
    assert any(s.id == session.id for s in client.sessions(["FINISHED"]))

    patterns = session.patterns()
    assert patterns.dtype == np.float32 and patterns.shape == (4, client.rig("sim:board").projector_columns)
    npy = tmp_path / "patterns.npy"
    sltune_cli(daemon[0], "patterns", "get", session.id, "--format", "npy", "-o", str(npy))
    from_cli = np.load(npy)
    assert from_cli.dtype == np.float32 and from_cli.shape == patterns.shape
    assert from_cli.tobytes() == patterns.tobytes(), "bit for bit"

    checkpoints = session.checkpoints()
    assert checkpoints and checkpoints[-1][1] == ITERATIONS
    at_checkpoint = session.patterns(checkpoints[-1][0])
    assert at_checkpoint.tobytes() == patterns.tobytes()

    decoder = session.decoder()
    assert decoder.kind == "zncc-nn5" and decoder.num_patterns == 4 and decoder.params.dtype == np.float32
    p = 5 * 4
    assert decoder.params.size == 4 * p * p + 4 * p + 32
    session.delete()
    assert all(s.id != session.id for s in client.sessions())


def test_pause_resume_and_stop(client):
    session = client.start("sim:board", iterations=100000, eval_interval=0)
    for event in session.watch(from_iteration=-1, max_rate=0):
        if isinstance(event, sltune.IterationEvent) and event.iteration >= 2:
            break  # leaving the loop cancels the stream
    assert session.pause().state == "PAUSED"
    assert session.resume().state == "RUNNING"
    with pytest.raises(sltune.DeadlineExceeded, match="still RUNNING after 1 s"):
        session.wait(timeout=1)
    session.stop()
    info = session.wait(timeout=60)
    assert info.state == "STOPPED" and 0 < info.iteration < 100000
    session.delete()


def test_a_warm_start_begins_from_another_sessions_patterns_and_a_mismatch_names_the_field(client):
    source = client.start("sim:board", iterations=4, eval_interval=0, jacobian_interval=100,
                          ground_truth_interval=100, seed=3)
    assert source.wait(timeout=120).state == "FINISHED"
    warm = client.start("sim:board", warm_start=source, iterations=2, eval_interval=0, jacobian_interval=100,
                        ground_truth_interval=100, seed=4)
    # The starting state is checkpoint c-00000000: the source's patterns, bit for bit.
    assert warm.patterns("c-00000000").tobytes() == source.patterns().tobytes()
    assert warm.wait(timeout=120).state == "FINISHED"
    with pytest.raises(sltune.InvalidArgument, match="spec.num_patterns is 5"):
        client.start("sim:board", warm_start=source, num_patterns=5, iterations=2)
    with pytest.raises(sltune.NotFound, match="warm_start.patterns.session"):
        client.start("sim:board", warm_start=(source, "c-00999999"), iterations=2)


def test_discover_cameras_lists_the_rigs_and_the_hosts_cameras(client):
    found = client.discover_cameras()
    assert "sim:board" in [rig.spec for rig in found.rigs]
    for camera in found.cameras:
        assert camera.kind in ("genicam", "v4l2", "libcamera")
        assert camera.id
    # Without asking, no discovery.
    assert "sim:board" in [rig.spec for rig in client.rigs()]
