"""A Slurm cluster of one node on localhost, for tests: munged, slurmctld and
slurmd from Debian's packages (slurm-wlm 22.05, munge 0.5), each started in the
foreground by this process, with every file in one private folder: the munge
key and socket, slurm.conf, the controller's state, the node's spool, pid files
and logs. Nothing goes to /etc, /run, /var or the default ports; stop() ends the
daemons and the jobs' processes and removes the folder.

The node is the machine with its CPU count capped at 2 (SlurmdParameters=
config_overrides, so slurmd trusts the file) and 8 GB of memory to schedule.
A TaskProlog gives every job a per-job TMPDIR that is deliberately deep (as
node-local scratch often is on real clusters: longer than a unix socket's
path allows once a program adds its own folder), and a TaskEpilog removes it.
cred_expire is 10 s instead of 120, so that a requeued job may start again
within seconds.

Runs as root only: slurmd starts every job as its submitting user.
"""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

PROGRAMS = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "scancel")
PACKAGES = "slurmctld slurmd slurm-client munge"

# Longer than a unix socket's 107 bytes once sltune adds "/sltune-sweep-XXXXXX/sltuned.sock".
DEEP_TMPDIR_PAD = "node-local-scratch/" + "x" * 40


def missing_programs():
    return [p for p in PROGRAMS if shutil.which(p) is None and not os.path.exists("/usr/sbin/" + p)]


def _program(name):
    return shutil.which(name) or "/usr/sbin/" + name


def _free_ports(count):
    """Ports free on loopback now, all different (held open together while chosen)."""
    sockets = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(count)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


class SingleNodeSlurm:
    def __init__(self):
        self.folder = None
        self.processes = {}
        self.env = None
        self.node = socket.gethostname().split(".")[0]

    # ---- start ------------------------------------------------------------------------------

    def start(self, timeout=60):
        # /tmp: munged's socket path must be short too. 0711: munged wants its socket's
        # folders searchable by everyone (clients of any uid connect to it).
        self.folder = tempfile.mkdtemp(prefix="slt-slurm-", dir="/tmp")
        os.chmod(self.folder, 0o711)
        self.env = dict(os.environ, SLURM_CONF=self.path("slurm.conf"))
        self._start_munge()
        self._write_config()
        for name in ("state", "spool", "scratch"):
            os.mkdir(self.path(name), 0o755)
        self._spawn("slurmctld", [_program("slurmctld"), "-D", "-i", "-f", self.path("slurm.conf")])
        self._spawn("slurmd", [_program("slurmd"), "-D", "-f", self.path("slurm.conf")])
        self._wait_for_idle_node(timeout)
        return self

    def path(self, *names):
        return os.path.join(self.folder, *names)

    def _spawn(self, name, argv):
        log = open(self.path(name + ".out"), "w")
        # Its own session: stop() can signal the daemon and whatever it forked.
        self.processes[name] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                                start_new_session=True)
        log.close()

    def _start_munge(self):
        os.mkdir(self.path("munge"), 0o755)
        subprocess.run([_program("mungekey"), "--create", "--keyfile", self.path("munge", "munge.key")],
                       check=True, capture_output=True)
        os.chmod(self.path("munge", "munge.key"), 0o600)
        self._spawn("munged", [_program("munged"), "--foreground",
                               "--socket=" + self.path("munge", "munge.socket"),
                               "--key-file=" + self.path("munge", "munge.key"),
                               "--log-file=" + self.path("munged.log"),
                               "--pid-file=" + self.path("munge", "munged.pid"),
                               "--seed-file=" + self.path("munge", "munged.seed")])
        deadline = time.monotonic() + 20
        while not os.path.exists(self.path("munge", "munge.socket")):
            if self.processes["munged"].poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("munged did not start: " + self.log("munged.out"))
            time.sleep(0.05)

    def _write_config(self):
        prolog, epilog = self.path("task_prolog.sh"), self.path("task_epilog.sh")
        scratch = self.path("scratch", DEEP_TMPDIR_PAD)
        with open(prolog, "w") as f:
            # A TaskProlog's "export NAME=VALUE" lines set the task's environment.
            f.write("#!/bin/sh\n"
                    f'd="{scratch}/job-$SLURM_JOB_ID"\n'
                    'mkdir -p "$d" && echo "export TMPDIR=$d"\n')
        with open(epilog, "w") as f:
            f.write(f'#!/bin/sh\nrm -rf "{scratch}/job-$SLURM_JOB_ID"\n')
        os.chmod(prolog, 0o755)
        os.chmod(epilog, 0o755)
        user = "root" if os.geteuid() == 0 else os.environ.get("USER", "")
        controller_port, node_port = _free_ports(2)
        lines = [
            "ClusterName=sltune-test",
            f"SlurmctldHost={self.node}(127.0.0.1)",
            f"SlurmctldPort={controller_port}",
            f"SlurmdPort={node_port}",
            f"SlurmUser={user}",
            f"SlurmdUser={user}",
            "AuthType=auth/munge",
            "CredType=cred/munge",
            f"AuthInfo=socket={self.path('munge', 'munge.socket')},cred_expire=10",
            f"StateSaveLocation={self.path('state')}",
            f"SlurmdSpoolDir={self.path('spool')}",
            f"SlurmctldPidFile={self.path('slurmctld.pid')}",
            f"SlurmdPidFile={self.path('slurmd.pid')}",
            f"SlurmctldLogFile={self.path('slurmctld.log')}",
            f"SlurmdLogFile={self.path('slurmd.log')}",
            f"TaskProlog={prolog}",
            f"TaskEpilog={epilog}",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SwitchType=switch/none",
            "MpiDefault=none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_CPU",
            "SchedulerType=sched/backfill",
            "SchedulerParameters=sched_interval=2,bf_interval=1",
            "AccountingStorageType=accounting_storage/none",
            "JobAcctGatherType=jobacct_gather/none",
            "JobCompType=jobcomp/none",
            "ReturnToService=2",
            "SlurmdParameters=config_overrides",
            "MinJobAge=600",
            f"NodeName={self.node} NodeAddr=127.0.0.1 CPUs=2 RealMemory=8000 State=UNKNOWN",
            "PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
        ]
        with open(self.path("slurm.conf"), "w") as f:
            f.write("\n".join(lines) + "\n")

    def _wait_for_idle_node(self, timeout):
        deadline = time.monotonic() + timeout
        state = ""
        while time.monotonic() < deadline:
            for name, process in self.processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f"{name} exited at start: " + self.logs())
            result = self.run(["sinfo", "-h", "-n", self.node, "-o", "%T"], check=False)
            state = result.stdout.strip()
            if result.returncode == 0 and state == "idle":
                return
            time.sleep(0.2)
        raise RuntimeError(f"the node is not idle after {timeout} s (sinfo: {state!r}): " + self.logs())

    # ---- use --------------------------------------------------------------------------------

    def run(self, argv, check=True, cwd=None, timeout=60):
        result = subprocess.run(argv, capture_output=True, text=True, env=self.env, cwd=cwd, timeout=timeout)
        if check and result.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} exited {result.returncode}: {result.stderr}")
        return result

    def job_states(self, job_id):
        """{job id (array tasks as "J_i"): (state, restarts)} of a job or array, from scontrol."""
        result = self.run(["scontrol", "-o", "show", "job", str(job_id)], check=False)
        states = {}
        for line in result.stdout.splitlines():
            fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
            key = fields.get("JobId", "")
            if fields.get("ArrayTaskId") not in (None, "N/A"):
                key = f"{fields['ArrayJobId']}_{fields['ArrayTaskId']}"
            states[key] = (fields.get("JobState", "?"), int(fields.get("Restarts", "0")))
        return states

    def log(self, name, max_bytes=3000):
        try:
            with open(self.path(name), errors="replace") as f:
                return f.read()[-max_bytes:]
        except OSError:
            return f"({name}: none)"

    def logs(self):
        return "\n".join(f"--- {n}\n{self.log(n)}" for n in ("munged.out", "slurmctld.log", "slurmd.log"))

    # ---- stop -------------------------------------------------------------------------------

    def stop(self):
        """Cancels every job, stops slurmd, slurmctld and munged (SIGTERM, then SIGKILL), and
        removes the folder. Returns the pids of processes that had to be killed."""
        killed = []
        if self.folder is None:
            return killed
        if "slurmctld" in self.processes and self.processes["slurmctld"].poll() is None:
            self.run(["scancel", "--full", "--user", str(os.geteuid())], check=False, timeout=20)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and self.run(["squeue", "-h"], check=False).stdout.strip():
                time.sleep(0.2)
        for name in ("slurmd", "slurmctld", "munged"):
            process = self.processes.get(name)
            if process is None or process.poll() is not None:
                continue
            process.terminate()
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                killed.append(process.pid)
                process.kill()
                process.wait()
            try:  # what it forked in its own session (slurmscriptd, slurmstepd) goes with it
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        shutil.rmtree(self.folder, ignore_errors=True)
        self.folder = None
        return killed


def main(argv):
    """python3 tests/python/slurm_cluster.py -- COMMAND...: starts the cluster, runs COMMAND
    with SLURM_CONF set (e.g. the submissions of deploy/slurm/sweep.sbatch's header), waits
    until no job is left, and stops the cluster. Exits with COMMAND's status, or 1 when a job
    did not complete."""
    if "--" not in argv or argv.index("--") == len(argv) - 1:
        print("usage: slurm_cluster.py -- COMMAND [ARG...]", file=sys.stderr)
        return 2
    command = argv[argv.index("--") + 1:]
    cluster = SingleNodeSlurm()
    try:
        cluster.start()
        print(f"slurm_cluster: node {cluster.node} idle; SLURM_CONF={cluster.env['SLURM_CONF']}", flush=True)
        status = subprocess.run(command, env=cluster.env).returncode
        while cluster.run(["squeue", "-h"], check=False).stdout.strip():
            time.sleep(2)
        states = cluster.run(["scontrol", "-o", "show", "job"], check=False).stdout
        ends = re.findall(r"JobId=(\S+) .*?JobState=(\S+)", states)
        print("slurm_cluster: jobs " + ", ".join(f"{j} {s}" for j, s in ends), flush=True)
        if status == 0 and any(s != "COMPLETED" for _, s in ends):
            status = 1
        return status
    finally:
        cluster.stop()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
