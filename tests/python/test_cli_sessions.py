"""The CLI's rough edges around sessions (issue 33), through the real binaries:
Ctrl-C while following a session says the session runs on, an ended session
shows no ETA, a --from that is not a pattern file says what --from takes, pause
and status agree on the iteration, a warm start says where it started from, and
a dry run refuses the warm start the start would refuse."""

import os
import signal
import subprocess
import time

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


def test_pause_answers_at_the_iteration_status_then_shows(client, daemon):
    session = client.start("sim:board", num_patterns=2, iterations=100000)
    try:
        for round_ in range(4):  # an iteration is nearly always in flight when the pause lands
            for event in session.watch(from_iteration=0, max_rate=0, timeout=120):
                if getattr(event, "iteration", -1) >= 2 * round_ + 1:
                    break
            line = sltune_cli(daemon[0], "pause", session.id).strip()
            assert line.startswith(f"session {session.id}: PAUSED at iteration "), line
            at_pause = int(line.split()[-1])
            time.sleep(0.5)
            status = sltune_cli(daemon[0], "status", session.id)
            progress = next(row for row in status.splitlines() if row.startswith("iteration"))
            assert progress.split()[1] == str(at_pause), (line, progress)
            assert session.info().iteration == at_pause
            sltune_cli(daemon[0], "resume", session.id)
    finally:
        session.stop()


def test_a_warm_start_says_where_it_started_from(client, daemon):
    source = client.start("sim:board", num_patterns=2, iterations=6, checkpoint_interval=3)
    source.wait(timeout=300)
    out = sltune_cli(daemon[0], "start", "--rig", "sim:board", "--num-patterns", "2", "--iterations", "2",
                     "--from", f"{source.id}:3", "--wait")
    assert (f"started from its warm start (session {source.id} checkpoint c-00000003 with its decoder) "
            "at iteration 0") in out, out
    assert "resumed from checkpoint c-00000000" not in out


def test_a_dry_run_refuses_the_warm_start_the_start_refuses(client, daemon):
    source = client.start("sim:board", num_patterns=2, iterations=3)
    source.wait(timeout=300)
    def run(*flags):
        return subprocess.run([SLTUNE, "--server", daemon[0], "start", "--rig", "sim:board", "--from", source.id,
                               *flags], capture_output=True, text=True, timeout=120)
    dry = run("--num-patterns", "6", "--dry-run")
    real = run("--num-patterns", "6", "--no-start")
    assert real.returncode == 4 and dry.returncode == real.returncode, (dry, real)  # INVALID_ARGUMENT
    message = "warm_start.patterns: they are K = 2 patterns, but spec.num_patterns is 6"
    assert message in real.stderr and message in dry.stderr, (dry.stderr, real.stderr)
    assert "captures" not in dry.stdout  # no estimate is printed for a start that would be refused
    fine = run("--num-patterns", "2", "--dry-run")
    assert fine.returncode == 0 and "captures" in fine.stdout, fine
