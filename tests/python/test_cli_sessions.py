"""The CLI's rough edges around sessions (issue 33), through the real binaries:
Ctrl-C while following a session says the session runs on, an ended session
shows no ETA, and a --from that is not a pattern file says what --from takes."""

import os
import signal
import subprocess

from conftest import BUILD, sltune_cli

SLTUNE = os.path.join(BUILD, "bin", "sltune")


def test_ctrl_c_during_start_wait_detaches_and_says_the_session_runs_on(client, daemon):
    process = subprocess.Popen([SLTUNE, "--server", daemon[0], "start", "--rig", "sim:board", "--num-patterns", "2",
                                "--iterations", "100000", "--wait"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        first = process.stdout.readline()  # the expected cost, then "session ID on sim:board: RUNNING, ..."
        while first and not first.startswith("session "):
            first = process.stdout.readline()
        assert first.startswith("session "), first
        session_id = first.split()[1]
        session = client.session(session_id)
        for event in session.watch(from_iteration=0, max_rate=0, timeout=120):
            if getattr(event, "iteration", -1) >= 1:
                break  # it runs, and the CLI is following it
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == -signal.SIGINT  # ended as the signal does
    assert (f"detached from session {session_id}: the session is still running (`sltune stop {session_id}` "
            "stops it") in err
    assert session.info().state == "RUNNING"
    session.stop()


def test_an_ended_session_shows_no_eta(client, daemon):
    finished = client.start("sim:board", num_patterns=2, iterations=3)
    finished.wait(timeout=300)
    stopped = client.start("sim:board", num_patterns=2, iterations=100000)
    for _ in stopped.watch(from_iteration=0, max_rate=0, timeout=120):
        break
    stopped.stop()
    for session, state in ((finished, "FINISHED"), (stopped, "STOPPED")):
        info = session.info()
        assert info.state == state and info.eta_s == 0
        table = sltune_cli(daemon[0], "ls").splitlines()
        row = next(line for line in table if line.startswith(session.id))
        assert row[table[0].index("ETA"):].split()[0] == "--", row
        status = sltune_cli(daemon[0], "status", session.id)
        assert "eta" in status and next(line for line in status.splitlines() if line.startswith("eta")).split()[-1] == "--"


def test_from_a_file_that_is_no_pattern_file_says_what_from_takes(daemon, tmp_path):
    table = tmp_path / "p.csv"
    table.write_text("column,pattern_0\n0,0.5\n")
    result = subprocess.run([SLTUNE, "--server", daemon[0], "start", "--rig", "sim:board", "--from", str(table)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 4
    assert "not valid JSON at line 1, column 1" in result.stderr
    assert "--from takes SESSION[:CHECKPOINT] or a pattern file in the JSON of docs/pattern-format.md" in result.stderr
    assert "json.exception" not in result.stderr
