"""sltune: the Python client of sltuned, the structured-light pattern tuner.

    import sltune
    with sltune.Client() as client:              # $SLTUNE_SERVER or the default socket
        with client.start("sim:board", preset="balanced", iterations=300) as session:
            for event in session.watch():
                if isinstance(event, sltune.IterationEvent):
                    print(event.iteration, event.loss, event.eta_s)
            patterns = session.patterns()        # (K, N) float32
        sltune.save_patterns("tuned.json", patterns)

Every failed call raises a subclass of :class:`SltuneError` (InvalidArgument,
NotFound, ...) with the gRPC status code and the daemon's message. The
generated protobuf modules are in ``sltune.v1``.
"""

from .client import Client, RigShow, Session
from .sweep import SweepResults, sweep_report
from .errors import *  # noqa: F401,F403  (the exception classes)
from .errors import SltuneError
from .types import (Calibration, CheckpointEvent, CostEstimate, CostReport, Decoder, DiscoveredCamera,
                    EvaluateResult, Event, Exposure, IterationEvent, Metrics, MetricsEvent, Preview, RigCheckReport,
                    RigDiscovery, RigInfo, ScanResult, SessionInfo, StateEvent, VersionInfo, WarningEvent,
                    load_patterns, save_patterns)

from ._version import __version__  # the project's version, written by CMake
