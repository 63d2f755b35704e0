"""Fixtures of the Python client's tests: a real sltuned from the build tree on a
temporary unix socket (and one on TCP with TLS and a token), and the build tree's
sltune package on sys.path (never an installed one).

SLTUNE_BUILD_DIR: the CMake tree (default: build/ at the repository's root).
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("SLTUNE_BUILD_DIR", os.path.join(REPO, "build"))
sys.path.insert(0, os.path.join(BUILD, "python"))


def _start_daemon(folder, extra_args):
    ready = os.path.join(folder, "ready.json")
    log = open(os.path.join(folder, "sltuned.log"), "w")
    process = subprocess.Popen([os.path.join(BUILD, "bin", "sltuned"), "--state-dir", os.path.join(folder, "state"),
                                "--ready-file", ready, "--log-format", "plain"] + extra_args,
                               stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30
    while not os.path.exists(ready):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            pytest.fail("sltuned did not start: " + open(os.path.join(folder, "sltuned.log")).read()[-2000:])
        time.sleep(0.05)
    return process


def _stop_daemon(process):
    process.terminate()
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


@pytest.fixture(scope="session")
def daemon():
    """(address, folder) of a private sltuned on a unix socket. A short folder in
    /tmp: a unix socket's path has at most 107 bytes."""
    folder = tempfile.mkdtemp(prefix="slt-py-", dir="/tmp")
    process = _start_daemon(folder, ["--listen", os.path.join(folder, "s.sock")])
    yield "unix:" + os.path.join(folder, "s.sock"), folder
    _stop_daemon(process)
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session")
def client(daemon):
    import sltune
    assert sltune.__file__.startswith(os.path.join(BUILD, "python")), f"testing {sltune.__file__}, not the build's"
    with sltune.Client(daemon[0]) as c:
        yield c


@pytest.fixture(scope="session")
def tcp_daemon():
    """(address, ca_file, token_file) of a private sltuned on TCP with TLS and a bearer token;
    its certificate names "localhost"."""
    if shutil.which("openssl") is None:
        pytest.skip("the openssl CLI is missing (apt-get install openssl): needed to make a test certificate")
    folder = tempfile.mkdtemp(prefix="slt-py-tcp-", dir="/tmp")
    cert, key, token = (os.path.join(folder, name) for name in ("cert.pem", "key.pem", "token"))
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=localhost",
                    "-addext", "subjectAltName=DNS:localhost", "-keyout", key, "-out", cert],
                   check=True, capture_output=True)
    with open(token, "w") as f:
        f.write("py-test-token-0123456789abcdef\n")
    os.chmod(token, 0o600)
    process = _start_daemon(folder, ["--listen", "", "--tcp", "127.0.0.1:0", "--tls-cert", cert,
                                     "--tls-key", key, "--token-file", token])
    with open(os.path.join(folder, "ready.json")) as f:
        addresses = [a for a in json.load(f)["addresses"] if not a.startswith("unix:")]
    assert addresses, "the TCP daemon's ready file names no TCP address"
    yield addresses[0], cert, token
    _stop_daemon(process)
    shutil.rmtree(folder, ignore_errors=True)


def sltune_cli(address, *args):
    """Runs the CLI of the same build; returns its stdout."""
    result = subprocess.run([os.path.join(BUILD, "bin", "sltune"), "--server", address, *args],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"sltune {' '.join(args)}: {result.stderr}"
    return result.stdout
