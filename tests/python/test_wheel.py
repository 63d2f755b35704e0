"""The wheel (bash deploy/package.sh --wheel) installs into a fresh venv made with
--system-site-packages, whose grpcio, protobuf and numpy are Debian's (the minimum
versions pyproject.toml states), and the package it installs talks to a daemon
from outside the source and build trees."""

import glob
import os
import subprocess

from conftest import BUILD, REPO


def test_the_wheel_installs_into_a_fresh_venv_and_reaches_the_daemon(daemon, tmp_path):
    packages = os.path.join(BUILD, "packages")
    built = subprocess.run(["bash", os.path.join(REPO, "deploy", "package.sh"), "--wheel"], capture_output=True,
                           text=True, timeout=600)
    assert built.returncode == 0, built.stderr
    wheels = sorted(glob.glob(os.path.join(packages, "sltune-*.whl")), key=os.path.getmtime)
    assert wheels, built.stdout
    # The build tree's package is left as CMake made it (pip builds from a copy).
    assert not os.path.exists(os.path.join(BUILD, "python", "build"))
    assert not glob.glob(os.path.join(BUILD, "python", "*.egg-info"))

    venv = tmp_path / "venv"
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    python = str(venv / "bin" / "python")
    # --no-index: the dependencies must be satisfied by what is installed (Debian's).
    installed = subprocess.run([python, "-m", "pip", "install", "--no-index", wheels[-1]], capture_output=True,
                               text=True, timeout=300)
    assert installed.returncode == 0, installed.stdout + installed.stderr

    script = ("import sltune, sys; c = sltune.Client(sys.argv[1]); print(sltune.__file__); "
              "print(c.version().version, c.rig('sim:board').projector_columns)")
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    ran = subprocess.run([python, "-c", script, daemon[0]], capture_output=True, text=True, timeout=120,
                         cwd=str(tmp_path), env=env)
    assert ran.returncode == 0, ran.stderr
    where, answer = ran.stdout.splitlines()[:2]
    assert where.startswith(str(venv)), where  # the venv's copy, not the build tree's
    version, columns = answer.split()
    assert int(columns) > 0
    import sltune  # noqa: PLC0415 (the build tree's: conftest puts it first on sys.path)
    assert version == sltune.__version__


def test_packaging_without_a_build_tree_says_what_to_run_first(tmp_path):
    """A fresh clone has no build/: package.sh says to run deploy/setup.sh first."""
    (tmp_path / "deploy").mkdir()
    script = tmp_path / "deploy" / "package.sh"
    script.write_bytes(open(os.path.join(REPO, "deploy", "package.sh"), "rb").read())
    for option in ([], ["--wheel"], ["--install-python"]):
        result = subprocess.run(["bash", str(script)] + option, capture_output=True, text=True, timeout=60)
        assert result.returncode == 1, result.stderr
        assert f"no build tree at {tmp_path}/build: run 'bash deploy/setup.sh' first" in result.stderr
