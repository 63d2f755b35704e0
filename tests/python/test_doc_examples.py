"""Every command example in docs/cli.md and docs/python.md runs against a real
daemon on the virtual rig, and a transcript's output has the doc's shape: the
same lines with every number masked (so that a doc example that no longer runs,
or whose output changed, fails here).

What is changed to keep this short, and nothing else: tuning runs get a few
iterations (``--iterations 3`` appended or substituted), a session id in an
example is the one the example before it started, and ``./build/bin/sltuned &``
is the test's own daemon (SLTUNE_SERVER points at it)."""

import os
import re
import shlex
import signal
import subprocess
import sys

import pytest

from conftest import BUILD, REPO

SESSION_ID = re.compile(r"s-\d{8}-\d{6}-[0-9a-f]{4}")
SHORT = "3"  # iterations of every tuning an example starts


def doc_blocks(name):
    with open(os.path.join(REPO, "docs", name), encoding="utf-8") as source:
        return re.findall(r"```(\w*)\n(.*?)```", source.read(), re.S)


def shape(text):
    """Lines with numbers masked (#), braille plots masked (~) and runs of spaces as one."""
    text = re.sub(r"[\u2800-\u28ff]+", "~", text)
    text = re.sub(r"\d+(\.\d+)?(e[+-]?\d+)?", "#", text)
    return [re.sub(r"\s+", " ", line).strip() for line in text.strip().splitlines() if line.strip()]


def transcripts(block):
    """[(command, [expected output lines])] of a block of ``$ command`` lines and their output."""
    out = []
    for line in block.splitlines():
        if line.startswith("$ "):
            out.append((line[2:], []))
        elif out:
            out[-1][1].append(line)
    return out


def sltune_argv(command, daemon_address):
    words = shlex.split(command.split("#")[0])
    assert words[0] == "sltune", command
    return [os.path.join(BUILD, "bin", "sltune"), "--server", daemon_address] + words[1:]


def environment(daemon_address):
    return dict(os.environ, SLTUNE_SERVER=daemon_address, PYTHONPATH=os.path.join(BUILD, "python"),
                MPLCONFIGDIR=os.path.join(BUILD, "mpl-doc-examples"))


def cli_transcript_blocks():
    return [block for lang, block in doc_blocks("cli.md") if not lang and "$ sltune" in block]


def test_the_docs_have_the_examples_this_test_runs():
    assert len(cli_transcript_blocks()) >= 3
    assert any(lang == "sh" for lang, _ in doc_blocks("cli.md"))
    assert sum(lang == "python" for lang, _ in doc_blocks("python.md")) >= 2


@pytest.mark.parametrize("index", range(len(cli_transcript_blocks())))
def test_a_cli_transcript_runs_and_prints_what_the_doc_shows(daemon, index, tmp_path):
    block = cli_transcript_blocks()[index]
    background = []
    try:
        for command, expected in transcripts(block):
            words = command.split("#")[0].rstrip()
            argv = sltune_argv(words.removesuffix("&"), daemon[0])
            if words.endswith("&"):
                # Held until the end of the block (a show): its first line is what the doc shows.
                process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                           cwd=tmp_path)
                background.append(process)
                printed = process.stdout.readline()
                assert shape(printed) == shape("\n".join(expected)), command
                continue
            result = subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=tmp_path)
            printed = result.stdout + result.stderr
            assert shape(printed) == shape("\n".join(expected)), f"$ {command}\n{printed}"
    finally:
        for process in background:
            process.send_signal(signal.SIGINT)
            process.communicate(timeout=60)


def test_the_cli_quick_start_runs(daemon, tmp_path):
    lang, block = next((lang, block) for lang, block in doc_blocks("cli.md") if lang == "sh")
    session_id = None
    for line in block.splitlines():
        command = line.split("#")[0].strip()
        if not command:
            continue
        words = shlex.split(command)
        if words[:2] == ["sltune", "demo"]:
            words += ["--quick", "--iterations", SHORT, "--out", str(tmp_path / "demo")]
        if words[:2] == ["sltune", "start"] and "--iterations" not in words:
            words += ["--iterations", SHORT]
        if "--iterations" in words:
            words[words.index("--iterations") + 1] = SHORT
        if session_id:
            words = [SESSION_ID.sub(session_id, word) for word in words]
        argv = sltune_argv(shlex.join(words), daemon[0])
        result = subprocess.run(argv, capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert result.returncode == 0, f"{command}\n{result.stdout[-2000:]}{result.stderr[-2000:]}"
        if words[:2] == ["sltune", "start"]:
            session_id = SESSION_ID.search(result.stdout).group(0)
    assert (tmp_path / "patterns.npy").read_bytes()[:6] == b"\x93NUMPY"


def test_the_python_examples_run(daemon, tmp_path):
    blocks = [block for lang, block in doc_blocks("python.md") if lang == "python"]
    script = "import sltune\n" + "\n".join(blocks)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                            cwd=tmp_path, env=environment(daemon[0]))
    assert result.returncode == 0, result.stderr[-3000:]
    focus, keep = result.stdout.strip().splitlines()[-2:]
    assert float(focus) > 0 and "exposure" in keep

    lang, shell = next((lang, block) for lang, block in doc_blocks("python.md") if lang == "sh")
    for line in shell.splitlines():
        words = shlex.split(line.split("#")[0])
        if not words or words[0].endswith("sltuned"):
            continue  # the daemon: the test's own
        assert words[0] == "python3", line
        argv = [sys.executable, os.path.join(REPO, words[1])] + words[2:] + ["--iterations", SHORT]
        result = subprocess.run(argv, capture_output=True, text=True, timeout=600, cwd=tmp_path,
                                env=environment(daemon[0]))
        assert result.returncode == 0, result.stderr[-3000:]
