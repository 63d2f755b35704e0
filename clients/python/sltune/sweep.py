"""Sweeps from Python: :meth:`Client.sweep_plan`, :meth:`Client.sweep` and
:func:`sweep_report` run the ``sltune sweep`` command, which holds the one
sweep library (plans, slices, merging, the report: clients/sweep), against the
client's daemon, and read back the JSON it writes. So the sweep needs the
``sltune`` CLI of the same release: ``$SLTUNE_CLI``, else ``sltune`` on PATH
(deploy/setup.sh and the Debian package install it). A sweep is resumable as
the CLI's is: run it again with the same ``out`` and the points done are kept.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from typing import Optional, Sequence

from .errors import (FailedPrecondition, InvalidArgument, NotFound, SltuneError, Unauthenticated, Unavailable)

# The CLI's exit codes (clients/include/sltune/client/exit_codes.h) as the package's errors.
_BY_EXIT_CODE = {1: InvalidArgument, 2: Unavailable, 3: NotFound, 4: InvalidArgument, 7: Unauthenticated,
                 8: FailedPrecondition}


def cli_path() -> str:
    """The ``sltune`` CLI the sweep calls run: ``$SLTUNE_CLI``, else ``sltune`` on PATH."""
    path = os.environ.get("SLTUNE_CLI") or shutil.which("sltune")
    if not path:
        raise FailedPrecondition("the sweep calls run the sltune CLI, which is not on PATH: install sltune "
                                 "(deploy/setup.sh) or set SLTUNE_CLI to its path", call="sweep")
    return path


def run_cli(args: Sequence[str], call: str, timeout: Optional[float] = None) -> str:
    """Runs ``sltune ARGS``; returns its stdout, or raises the package's error for its
    exit code, with the CLI's message (its last line on stderr)."""
    result = subprocess.run([cli_path(), *args], capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        message = lines[-1] if lines else f"sltune exited with {result.returncode}"
        if message.startswith("sltune: "):
            message = message[len("sltune: "):]
        raise _BY_EXIT_CODE.get(result.returncode, SltuneError)(message, call=call)
    return result.stdout


@dataclass
class SweepResults:
    """A sweep's results as `sltune sweep merge` writes them (docs/tradeoffs.md):
    ``points`` one result per point done (its id, factor, value, spec, session,
    metrics and costs), ``missing`` the ids of the points not done yet,
    ``references`` one result per reference code of the plan done (its id, code,
    K, decoder, metrics and its cost: one scan's K captures),
    ``missing_references`` the ids of those not done yet, ``path`` the merged file."""
    points: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    references: list = field(default_factory=list)
    missing_references: list = field(default_factory=list)
    path: str = ""
    raw: dict = field(default_factory=dict, repr=False)

    @classmethod
    def load(cls, path: str) -> "SweepResults":
        with open(path, encoding="utf-8") as file:
            merged = json.load(file)
        return cls(points=list(merged.get("points", [])), missing=list(merged.get("missing", [])),
                   references=list(merged.get("references", [])),
                   missing_references=list(merged.get("missing_references", [])), path=path, raw=merged)


def plan_args(plan: Optional[str], iterations_scale: float, slice_: str) -> list:
    args = ["--iterations-scale", repr(float(iterations_scale)), "--slice", slice_]
    return (["--plan", os.fspath(plan)] if plan else []) + args


def sweep_report(merged: str, doc: Optional[str] = None, figures: Optional[str] = None) -> str:
    """Writes the trade-off page and its PNG plots from a merged results file
    (`sltune sweep report`); returns the page's path. No daemon is needed."""
    args = ["sweep", "report", os.fspath(merged)]
    if doc:
        args += ["--doc", os.fspath(doc)]
    if figures:
        args += ["--figures", os.fspath(figures)]
    run_cli(args, "sweep_report")
    return os.fspath(doc) if doc else os.path.join("sweep-report", "report.md")
