"""The example script runs against a daemon and writes its two PNGs."""

import os
import subprocess
import sys

from conftest import BUILD, REPO


def test_tune_and_plot_writes_the_loss_and_the_patterns(daemon, tmp_path):
    script = os.path.join(REPO, "clients", "python", "examples", "tune_and_plot.py")
    env = dict(os.environ, PYTHONPATH=os.path.join(BUILD, "python"), MPLCONFIGDIR=str(tmp_path / "mpl"))
    result = subprocess.run([sys.executable, script, "--server", daemon[0], "--iterations", "30", "--out",
                             str(tmp_path)], capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr
    for name in ("loss.png", "patterns.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000, name
    assert "wrote" in result.stdout and "FINISHED" in result.stdout
    assert "preset balanced, 30 iterations" in result.stdout
    import sltune  # noqa: PLC0415 (the build tree's, conftest puts it on the path)
    assert sltune.load_patterns(tmp_path / "patterns.json").shape[0] == 4
