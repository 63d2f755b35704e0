"""deploy/slurm/sweep.sbatch on a real Slurm (issue 19): a single-node cluster on
localhost (slurm_cluster.py) runs the sweep of a tiny plan as an array of 2 and
then the dependent merge job, both submitted with the commands of the script's
own header. Task 0 is requeued while it runs and must resume; the jobs' TMPDIR is
deeper than a unix socket's path allows. The merged results must equal those of
the same plan run unsliced without Slurm, and the cluster must leave no process
and no file behind.
"""

import json
import os
import re
import shutil
import subprocess
import tempfile
import time

import pytest

from conftest import BUILD, REPO
from slurm_cluster import PACKAGES, SingleNodeSlurm, missing_programs

SCRIPT = os.path.join(REPO, "deploy", "slurm", "sweep.sbatch")
SUBMIT_ARRAY = "sbatch --parsable deploy/slurm/sweep.sbatch"

# Three short sessions on sim:board (slice 0/2: sessions 0 and 2; slice 1/2: session 1).
TINY_PLAN = {
    "format": "sltune-sweep-plan", "version": 1, "name": "slurm-tiny", "description": "tests/python/test_slurm.py",
    "train_rig": "sim:board", "test_rig": "sim:board", "capture_rate_hz": 15, "checkpoint_interval": 10,
    "base": {"iterations": 30, "optimizer": "OPTIMIZER_KIND_ADAM", "learning_rate": 0.01, "eval_interval": 10,
             "ground_truth_interval": 10, "jacobian_interval": 10, "seed": 3},
    "points": [
        {"id": "K=4", "factor": "num_patterns", "value": 4, "spec": {}},
        {"id": "iterations=10", "factor": "iterations", "value": 10, "spec": {}, "checkpoint": 10},
        {"id": "K=3", "factor": "num_patterns", "value": 3, "spec": {"num_patterns": 3}},
        {"id": "decoder=zncc3", "factor": "decoder", "value": "zncc3", "spec": {"decoder": "zncc3"}},
    ],
}

# Where a Slurm or munge install would put files of its own, had the cluster used a default path.
SYSTEM_FOLDERS = ("/run", "/var/spool", "/var/log", "/var/lib", "/dev/shm", "/etc/slurm", "/etc/munge",
                  "/var/lib/slurm", "/var/log/slurm", "/var/lib/munge", "/var/log/munge")
# What this test, its cluster and its jobs name (not the other tests' daemons, "slt-py-...",
# which may come and go beside it).
OURS = re.compile(r"slurm|munge|sltune-sweep|slt-sweep-|slt-slurm-")

pytestmark = [
    pytest.mark.skipif(bool(missing_programs()),
                       reason=f"Slurm is not installed (missing {', '.join(missing_programs())}): "
                              f"apt-get install {PACKAGES} (deploy/setup.sh --tests installs them)"),
    pytest.mark.skipif(os.geteuid() != 0, reason="slurmd must run as root to start jobs as their user"),
]


def header_commands():
    """The commands of the script's header: its "#   " lines."""
    with open(SCRIPT) as f:
        return [line[4:].rstrip("\n") for line in f if line.startswith("#   ") and line[4:].strip()]


def snapshot():
    names = set()
    for folder in SYSTEM_FOLDERS + ("/tmp",):
        if os.path.isdir(folder):
            names |= {os.path.join(folder, n) for n in os.listdir(folder) if OURS.search(n)}
    return names


def processes_mentioning(text):
    """pids of processes whose command line or environment holds `text`."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        for part in ("cmdline", "environ"):
            try:
                with open(f"/proc/{pid}/{part}", "rb") as f:
                    if text.encode() in f.read():
                        found.append((int(pid), part))
                        break
            except OSError:
                pass
    return found


def results(folder):
    out = {}
    for name in os.listdir(os.path.join(folder, "points")):
        with open(os.path.join(folder, "points", name)) as f:
            point = json.load(f)
        out[point["id"]] = point
    return out


def wait_for(what, predicate, timeout, cluster):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    pytest.fail(f"{what}: not within {timeout} s\n" + cluster.logs())


def test_the_sweep_runs_as_an_array_job_resumes_after_a_requeue_and_merges_to_the_unsliced_run():
    before = snapshot()
    # The submission folder: a checkout's layout (the script, build/ with sltune and sltuned).
    work = tempfile.mkdtemp(prefix="slt-sweep-", dir="/tmp")
    cluster = SingleNodeSlurm()
    try:
        os.makedirs(os.path.join(work, "deploy", "slurm"))
        shutil.copy(SCRIPT, os.path.join(work, "deploy", "slurm"))
        os.symlink(BUILD, os.path.join(work, "build"))
        plan = os.path.join(work, "tiny.json")
        with open(plan, "w") as f:
            json.dump(TINY_PLAN, f)

        # The same plan unsliced, without Slurm (a private daemon; nothing answers at --server).
        unsliced = subprocess.run([os.path.join(BUILD, "bin", "sltune"), "--server", "unix:" + work + "/nobody.sock",
                                   "sweep", "run", "--plan", plan, "--out", os.path.join(work, "unsliced")],
                                  capture_output=True, text=True, timeout=600)
        assert unsliced.returncode == 0, unsliced.stdout + unsliced.stderr

        cluster.start()
        # The header's commands, in order: the array gets 2 tasks of 1 CPU and the tiny plan.
        commands = header_commands()
        assert len(commands) == 3 and SUBMIT_ARRAY in commands[1], commands
        commands[1] = commands[1].replace(
            SUBMIT_ARRAY, "sbatch --parsable --array=0-1 --cpus-per-task=1 deploy/slurm/sweep.sbatch --plan " + plan)
        assert commands[2].startswith("sbatch --parsable --dependency=afterok:$jid "), commands[2]
        submit = "\n".join(["set -euo pipefail", commands[0], commands[1], 'echo "array $jid"',
                            "merge=$(" + commands[2] + ")", 'echo "merge $merge"'])
        submitted = cluster.run(["bash", "-c", submit], cwd=work)
        ids = dict(line.split() for line in submitted.stdout.splitlines())
        array, merge = ids["array"], ids["merge"]

        # Requeue task 0 as soon as its first session has written a point: its second is in flight.
        task0 = f"{array}_0"
        wait_for("a point of slice 0 while task 0 runs",
                 lambda: cluster.job_states(array).get(task0, ("",))[0] == "RUNNING"
                 and os.path.isdir(os.path.join(work, "sweep-out", "slice-0", "points"))
                 and os.listdir(os.path.join(work, "sweep-out", "slice-0", "points")), 300, cluster)
        points0 = os.path.join(work, "sweep-out", "slice-0", "points")
        cluster.run(["scontrol", "requeue", task0])
        # Written before the requeue took effect (the first start may finish one more point as it stops).
        done_before = {n: open(os.path.join(points0, n)).read() for n in os.listdir(points0) if n.endswith(".json")}

        state = wait_for("the merge job's end",
                         lambda: cluster.job_states(merge).get(merge, ("",))[0] in
                         ("COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "OUT_OF_MEMORY", "NODE_FAIL"), 600, cluster)
        logs = {name: open(os.path.join(work, name), errors="replace").read()
                for name in os.listdir(work) if name.endswith(".log")}
        assert cluster.job_states(merge)[merge][0] == "COMPLETED", (logs, cluster.logs())
        tasks = cluster.job_states(array)
        assert tasks[task0] == ("COMPLETED", 1), tasks
        assert tasks[f"{array}_1"] == ("COMPLETED", 0), tasks

        # Task 0 ran twice into one appended log, and its second start skipped what the first had done.
        log0 = logs[f"sltune-sweep-{array}_0.log"]
        assert "start 1," in log0 and "start 2," in log0, log0
        assert "DUE TO JOB REQUEUE" in log0, log0
        first, second = log0[:log0.index("start 2,")], log0[log0.index("start 2,"):]
        assert "Slice 0/2" not in first, log0  # the first start was cut off, and said so once, quietly
        assert first.count("stopping on a signal") == 1 and "failed:" not in first, log0
        assert "Slice 0/2: 3 of 3 points done" in second, log0
        assert done_before, "no point was done before the requeue"
        for name, text in done_before.items():  # skipped, not written again
            assert open(os.path.join(points0, name)).read() == text, name
            evaluated = re.compile(rf" {re.escape(name[:-len('.json')])}: [0-9.]+% no error")
            assert not evaluated.search(second), (name, log0)
        # Every task's private daemon started under the deep per-job TMPDIR.
        for name in (f"sltune-sweep-{array}_0.log", f"sltune-sweep-{array}_1.log"):
            assert "starting a private one" in logs[name], logs[name]

        # The merge: every point of the plan, in the plan's order, equal to the unsliced run.
        with open(os.path.join(work, "sweep-out", "merged.json")) as f:
            merged = json.load(f)
        expected = results(os.path.join(work, "unsliced"))
        assert [p["id"] for p in merged["points"]] == [p["id"] for p in TINY_PLAN["points"]]
        assert merged["missing"] == []
        for point in merged["points"]:
            reference = expected[point["id"]]
            for key in ("metrics", "iterations", "session_iterations", "num_patterns", "decoder"):
                assert point[key] == reference[key], (point["id"], key, point[key], reference[key])
            assert point["cost"]["captures"] == reference["cost"]["captures"], point["id"]
        assert merged["points"][0]["metrics"]["exact"] > 0.3, merged["points"][0]["metrics"]
        # Where each slice ran, recorded by `sweep run` and stated by the report.
        version = cluster.run(["sbatch", "--version"]).stdout.split()[1]
        for i, starts in ((0, 2), (1, 1)):
            with open(os.path.join(work, "sweep-out", f"slice-{i}", "slice.json")) as f:
                scheduler = json.load(f)["scheduler"]
            assert scheduler["name"] == "slurm" and scheduler["version"] == version, scheduler
            assert (scheduler["array_job_id"], scheduler["array_task_id"]) == (array, str(i)), scheduler
            assert int(scheduler.get("restarts", "0")) == starts - 1, scheduler  # set from the first restart on
        with open(os.path.join(work, "docs", "tradeoffs.md")) as f:
            doc = f.read()
        assert "slurm-tiny" in doc
        assert (f"Ran under Slurm {version} (cluster sltune-test) through `deploy/slurm/sweep.sbatch`: "
                f"slice 0/2 as job {array}_0 on node {cluster.node} (started 2 times: requeued or resubmitted) "
                f"and slice 1/2 as job {array}_1 on node {cluster.node}") in doc
        assert os.path.exists(os.path.join(work, "docs", "tradeoffs", "accuracy_vs_captures.png"))
    finally:
        folder = cluster.folder
        killed = cluster.stop()
        shutil.rmtree(work, ignore_errors=True)
    # Nothing left: no process of the cluster or its jobs, no file.
    assert killed == [], f"daemons that ignored SIGTERM: {killed}"
    if folder:
        assert processes_mentioning(folder) == []
        assert not os.path.exists(folder)
    assert processes_mentioning(work) == []
    assert snapshot() == before
