"""The client: :class:`Client` (a connection to sltuned) and :class:`Session`.

Every method is one or a few calls of the sltune.v1.Tuner service
(proto/sltune/v1/tuner.proto, docs/daemon.md); a failed call raises the
:mod:`sltune.errors` subclass of its status code with the daemon's message.
"""

from __future__ import annotations

import json
import os
import time
from contextlib import closing
from typing import Iterator, Optional, Sequence, Union

import grpc
import numpy as np

from . import _channel, sweep as _sweep
from ._messages import enum_number
from .errors import Cancelled, DeadlineExceeded, FailedPrecondition, from_rpc_error
from .types import (CostReport, Exposure, Preview, Calibration, Decoder, EvaluateResult, Event, Metrics,
                    RigCheckReport, RigDiscovery, RigInfo, ScanResult, SessionInfo, VersionInfo, event_from_proto,
                    float_image, frame, frame_array, pattern_set, patterns_array)
from .v1 import tuner_pb2 as pb
from .v1 import tuner_pb2_grpc

# Deadline of the calls that return at once (the CLI's kUnaryTimeoutS).
UNARY_TIMEOUT_S = 30.0

# What a pattern argument may be: a (K, N) array, a Session (its current
# patterns), (Session, checkpoint_id), or a classic code's name ("mps16",
# "hamiltonian", "gray", "gray-ps", "alacarte").
Patterns = Union[np.ndarray, "Session", tuple, str]
# A decoder argument: a Decoder (weights), a Session (its decoder), an
# untrained spec ("zncc5", "zncc-nn5"), or "own" (gray and gray-ps's own decoder).
DecoderArg = Union[Decoder, "Session", str, None]

_CLIENT_FIELDS = ("name", "wait_for_rig", "checkpoint_interval", "warm_start", "warm_decoder")


def _tuning_spec(spec: dict, call: str = "start") -> pb.TuningSpec:
    """TuningSpec from keyword arguments named like its fields (docs/daemon.md lists
    each field's default and range; the daemon checks them). An enum field takes
    its value's name in any case, as the CLI does (``optimizer="adam"``)."""
    message = pb.TuningSpec()
    fields = message.DESCRIPTOR.fields_by_name
    for key, value in spec.items():
        if key not in fields:
            raise TypeError(f"{call}(): unknown spec field '{key[:40]}'; TuningSpec's fields are: "
                            + ", ".join(sorted(fields)) + "; and " + ", ".join(_CLIENT_FIELDS))
        if fields[key].enum_type is not None and isinstance(value, str):
            value = enum_number(fields[key].enum_type, value, "spec." + key)
        if key == "penalty_table":
            message.penalty_table.CopyFrom(pb.PenaltyTable(**value) if isinstance(value, dict) else value)
            continue
        setattr(message, key, value)
    return message


class Client:
    """A connection to sltuned.

    Args:
        server: ``unix:/path/sltuned.sock`` (or the bare path) or ``HOST:PORT`` (TLS). Default:
            ``$SLTUNE_SERVER``, else the daemon's default socket (the first that
            exists of ``$RUNTIME_DIRECTORY/sltuned.sock``,
            ``$XDG_RUNTIME_DIR/sltune/sltuned.sock``, ``/run/sltune/sltuned.sock``).
        token_file: the bearer token for a TCP server; default ``$SLTUNE_TOKEN_FILE``.
        tls_ca: PEM file of the CA that signed a TCP server's certificate
            (default: the system's roots).
        tls_server_name: the name to check in the server's certificate.

    Nothing is contacted until a call. Use as a context manager, or call close().
    """

    def __init__(self, server: Optional[str] = None, token_file: Optional[str] = None,
                 tls_ca: Optional[str] = None, tls_server_name: Optional[str] = None):
        self.address = _channel.resolve_server(server)
        self._cli_flags = ["--server", self.address]  # the same daemon, for the CLI the sweeps run
        for flag, value in (("--token-file", token_file), ("--tls-ca", tls_ca),
                            ("--tls-server-name", tls_server_name)):
            if value:
                self._cli_flags += [flag, value]
        token = _channel.read_token(token_file)
        self._metadata = (("authorization", "Bearer " + token),) if token else ()
        self._channel = _channel.open_channel(self.address, tls_ca, tls_server_name)
        self._stub = tuner_pb2_grpc.TunerStub(self._channel)

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- calls -------------------------------------------------------------------

    def _call(self, name: str, request, timeout: Optional[float] = UNARY_TIMEOUT_S):
        try:
            return getattr(self._stub, name)(request, timeout=timeout, metadata=self._metadata)
        except grpc.RpcError as error:
            raise from_rpc_error(error, name) from None

    def _stream(self, name: str, request, timeout: Optional[float] = None) -> Iterator:
        """A server stream's messages; the call is cancelled when the caller stops early."""
        call = getattr(self._stub, name)(request, timeout=timeout, metadata=self._metadata)
        try:
            for message in call:
                yield message
        except grpc.RpcError as error:
            raise from_rpc_error(error, name) from None
        finally:
            call.cancel()

    # ---- the daemon and its rigs -------------------------------------------------

    def version(self) -> VersionInfo:
        """The daemon's release (``.version``) and API (``.api``, "sltune.v1")."""
        return VersionInfo.from_proto(self._call("GetVersion", pb.GetVersionRequest()))

    def rigs(self) -> list:
        """The rigs the daemon can use (RigInfo)."""
        return [RigInfo.from_proto(rig) for rig in self._call("ListRigs", pb.ListRigsRequest()).rigs]

    def discover_cameras(self) -> RigDiscovery:
        """The rigs, and the cameras on the daemon's host (GenICam, V4L2, libcamera):
        `.cameras` (kind, id, description; the spec is KIND:ID?...) and
        `.discovery_notes` (backends that could not look). Takes a second or two."""
        return RigDiscovery.from_proto(self._call("ListRigs", pb.ListRigsRequest(discover_cameras=True)))

    def rig(self, spec: str) -> RigInfo:
        """One rig (``spec`` as the CLI's --rig): geometry, state, holder, capabilities."""
        return RigInfo.from_proto(self._call("GetRig", pb.GetRigRequest(spec=spec)))

    def check_rig(self, spec: str, *, noise_frames: Optional[int] = None, stride: Optional[int] = None,
                  measure_support: Optional[bool] = None) -> RigCheckReport:
        """Measures ``spec`` as `sltune rig check` does (CheckRig): capture rate, latency,
        black and white levels, noise, the Jacobian's column support against ``stride``
        and plain-language ``warnings``. ``measure_support=False`` skips the slow part.
        Unset arguments take the daemon's defaults (tuner.proto states them)."""
        request = pb.CheckRigRequest(spec=spec)
        for key, value in (("noise_frames", noise_frames), ("stride", stride), ("measure_support", measure_support)):
            if value is not None:
                setattr(request, key, value)
        return RigCheckReport.from_proto(self._call("CheckRig", request, timeout=None))

    def estimate_cost(self, rig: str, *, warm_start: Optional[Patterns] = None,
                      warm_decoder: DecoderArg = None, **spec) -> CostReport:
        """What :meth:`start` with these arguments would cost, without starting it (the
        dry run of `sltune start --dry-run`): captures by phase, rig and compute seconds,
        and the resolved spec. ``spec``, ``warm_start`` and ``warm_decoder``: as for
        :meth:`start`; what start would refuse (an invalid spec, a warm start of another
        K or N) raises InvalidArgument here too."""
        request = pb.EstimateCostRequest(rig=rig, spec=_tuning_spec(spec, "estimate_cost"))
        self._set_warm_start(request.warm_start, warm_start, warm_decoder)
        return CostReport.from_proto(self._call("EstimateCost", request, timeout=None))

    # ---- sweeps (the sltune CLI's sweep library: sltune.sweep) -------------------

    def sweep_plan(self, plan: Optional[str] = None, *, iterations_scale: float = 1.0,
                   slice: str = "0/1") -> dict:
        """The sweep's points as `sltune sweep plan` prints them: the built-in plan, or
        the plan file ``plan`` (docs/sweep-plans.md), scaled by ``iterations_scale``
        ((0, 100]). A bad plan raises InvalidArgument naming the file and the key."""
        out = _sweep.run_cli(["sweep", "plan", *_sweep.plan_args(plan, iterations_scale, slice)], "sweep_plan")
        return json.loads(out)

    def sweep(self, out: str, plan: Optional[str] = None, *, iterations_scale: float = 1.0,
              slice: str = "0/1", parallel: int = 2, decode_repeats: int = 1,
              only: Optional[Sequence[str]] = None, timeout: Optional[float] = None) -> "_sweep.SweepResults":
        """Runs a slice of a sweep on this client's daemon (`sltune sweep run --out OUT`),
        then merges OUT (`sltune sweep merge --allow-missing`, into OUT/merged.json) and
        returns its results. Resumable: a point or reference code whose result is in OUT is not run again.
        Pass the merged file to :func:`sltune.sweep_report` for the page and plots."""
        args = ["sweep", "run", "--out", os.fspath(out), "--parallel", str(parallel),
                "--decode-repeats", str(decode_repeats), *_sweep.plan_args(plan, iterations_scale, slice)]
        if only:
            args += ["--only", ",".join(only)]
        _sweep.run_cli(self._cli_flags + args, "sweep", timeout=timeout)
        merged = os.path.join(os.fspath(out), "merged.json")
        _sweep.run_cli(["sweep", "merge", os.fspath(out), "--out", merged, "--allow-missing"], "sweep")
        return _sweep.SweepResults.load(merged)

    # ---- sessions ----------------------------------------------------------------

    def start(self, rig: str, *, name: str = "", wait_for_rig: bool = False,
              checkpoint_interval: Optional[int] = None, warm_start: Optional[Patterns] = None,
              warm_decoder: DecoderArg = None, **spec) -> "Session":
        """Creates a tuning session on ``rig`` and starts it.

        ``spec``: TuningSpec fields by name (``num_patterns=4, iterations=300,
        preset="balanced", optimizer="adam", until_converged=True, ...``); unset
        ones take the paper's defaults. A busy physical rig raises
        FailedPrecondition, as `sltune start` does; ``wait_for_rig=True`` queues the
        session until the rig is free (`sltune start --wait-for-rig`).

        ``warm_start``: initial patterns instead of random ones, as for
        :meth:`evaluate` (a Session, ``(Session, checkpoint_id)``, a (K, N) array
        or a code name); a session's decoder comes with them unless
        ``warm_decoder`` says otherwise. K and N must match (InvalidArgument).
        """
        request = pb.CreateSessionRequest(name=name, rig=rig, spec=_tuning_spec(spec), start=True,
                                          wait_for_rig=wait_for_rig)
        if checkpoint_interval is not None:
            request.checkpoint_interval = checkpoint_interval
        self._set_warm_start(request.warm_start, warm_start, warm_decoder)
        return Session(self, self._call("CreateSession", request).id)

    def _set_warm_start(self, message: pb.WarmStart, warm_start: Optional[Patterns],
                        warm_decoder: DecoderArg) -> None:
        if warm_start is None:
            return
        message.patterns.CopyFrom(self._pattern_source(warm_start))
        if warm_decoder is not None:
            message.decoder.CopyFrom(self._decoder_source(warm_decoder))

    def session(self, session_id: str) -> "Session":
        """An existing session (NotFound when there is none)."""
        session = Session(self, session_id)
        session.info()
        return session

    def sessions(self, states: Sequence[str] = ()) -> list:
        """SessionInfo of every session (only in these states, in any case, e.g.
        ["running", "paused"]), newest first."""
        if isinstance(states, str):
            states = [states]
        request = pb.ListSessionsRequest(states=[enum_number(pb.SessionState.DESCRIPTOR, state, f"states[{i}]")
                                                 for i, state in enumerate(states)])
        return [SessionInfo.from_proto(s) for s in self._call("ListSessions", request).sessions]

    # ---- using results -----------------------------------------------------------

    def evaluate(self, rig: str, patterns: Patterns, decoder: DecoderArg = None, *, num_patterns: int = 0,
                 tune_iterations: int = 0, return_maps: bool = False) -> EvaluateResult:
        """Projects ``patterns`` on ``rig``, decodes and scores against its ground truth.
        ``decoder=None``: the daemon's default, as the CLI's: the patterns' session's
        decoder when they come from a Session, else zncc5 (zncc-nn5 when
        ``tune_iterations`` > 0)."""
        request = pb.EvaluateRequest(rig=rig, patterns=self._pattern_source(patterns, num_patterns),
                                     return_maps=return_maps)
        if decoder is not None or tune_iterations:
            request.decoder.CopyFrom(self._decoder_source(decoder))
            request.decoder.tune_iterations = tune_iterations
        r = self._call("Evaluate", request, timeout=None)
        return EvaluateResult(metrics=Metrics.from_proto(r.metrics), truth=r.truth, error=float_image(r.error),
                              disparity=float_image(r.disparity), patterns=patterns_array(r.patterns),
                              decoder=Decoder.from_proto(r.decoder), capture_s=r.capture_s, decode_s=r.decode_s)

    def decode(self, images: np.ndarray, patterns: Patterns, decoder: DecoderArg = None, *,
               num_columns: int = 0, bit_depth: Optional[int] = None, subcolumn: bool = False,
               black: Optional[np.ndarray] = None, white: Optional[np.ndarray] = None) -> np.ndarray:
        """Decodes K camera images (K, H, W) into each pixel's projector column, (H, W)
        float32 with NaN where undecided; ``subcolumn=True``: refined to sub-column.
        ``num_columns``: N, needed only for a classic code's name. ``black`` and
        ``white`` (both or neither, (H, W) like the images, e.g. a scan's): only the
        pixels they say the projector lit are decided (docs/scanning.md).
        ``decoder=None``: the patterns' session's decoder, else zncc5 (as :meth:`evaluate`)."""
        stack = np.asarray(images)
        if stack.ndim != 3:
            raise ValueError(f"images: expected a (K, H, W) array, got shape {stack.shape}")
        request = pb.DecodeRequest(patterns=self._pattern_source(patterns, stack.shape[0]),
                                   images=[frame(image, bit_depth) for image in stack], num_columns=num_columns)
        if decoder is not None:
            request.decoder.CopyFrom(self._decoder_source(decoder))
        if (black is None) != (white is None):
            raise ValueError("black and white: give both or neither")
        if black is not None:
            request.black_image.CopyFrom(frame(black, bit_depth))
            request.white_image.CopyFrom(frame(white, bit_depth))
        r = self._call("Decode", request, timeout=None)
        if subcolumn:
            return float_image(r.subcolumn)
        column = np.array(r.column, dtype=np.float32).reshape(r.height, r.width)
        column[column < 0] = np.nan
        return column

    def calibrate(self, rig: str, *, scripted_poses: Sequence[int] = (), board: Optional[dict] = None,
                  on_event=None) -> Calibration:
        """Calibrates ``rig`` from a chessboard (docs/calibration.md). A virtual rig with
        scripted poses runs unattended (``scripted_poses``: which; default all).
        ``board``: inner_columns, inner_rows, square_m. ``on_event``: called with each
        CalibrationEvent message (progress, one per pose). Raises FailedPrecondition
        when too few poses were accepted."""
        request = pb.CalibrateRequest(rig=rig, scripted_poses=list(scripted_poses))
        if board:
            request.board.CopyFrom(pb.CalibrationBoard(**board))
        result = None
        for event in self._stream("Calibrate", request):
            if on_event is not None:
                on_event(event)
            if event.WhichOneof("event") == "result":
                result = event.result
        if result is None:
            raise FailedPrecondition("the calibration ended without a result (too few poses accepted)",
                                     call="Calibrate")
        return Calibration(result.calibration_json, result.camera_rms_px, result.projector_rms_px,
                           result.stereo_rms_px, result.baseline_m, result.poses_used, result.corners_used)

    # ---- setting a rig up (docs/hardware.md, "Set-up, step by step") -------------

    _FRAME_KINDS = ("white", "black", "gray", "checker", "columns", "rows", "pattern")

    @classmethod
    def _setup_frame(cls, frame: str, level: float, square: int, stripes: int, pattern) -> pb.SetupFrame:
        if frame == "grey":
            frame = "gray"
        if frame not in cls._FRAME_KINDS:
            raise ValueError(f"frame must be one of {', '.join(cls._FRAME_KINDS)}, got {frame!r}")
        message = pb.SetupFrame(kind=pb.SetupFrameKind.Value("SETUP_FRAME_KIND_" + frame.upper()), level=level,
                                square=square, stripes=stripes)
        if pattern is not None:
            message.pattern.extend(np.asarray(pattern, dtype=np.float32).ravel().tolist())
        return message

    def show(self, rig: str, frame: str = "white", *, level: float = 0.5, square: int = 0, stripes: int = 0,
             pattern=None, timeout: float = 0.0) -> "RigShow":
        """Puts a set-up frame on ``rig``'s projector and holds the rig (ShowOnRig) until the
        returned RigShow is stopped (``stop()``, or leaving its ``with`` block) or ``timeout``
        seconds pass (0 = the daemon's default). ``frame``: white, black, gray (``level``),
        checker (``square`` px), columns / rows (a ramp, or ``stripes`` px wide stripes),
        pattern (``pattern``: N values in [0, 1]). Returns once the frame is shown."""
        request = pb.ShowOnRigRequest(rig=rig, frame=self._setup_frame(frame, level, square, stripes, pattern),
                                      timeout_s=timeout)
        call = self._stub.ShowOnRig(request, metadata=self._metadata)
        try:
            first = next(call)
        except StopIteration:
            raise FailedPrecondition("the show ended before its frame was shown", call="ShowOnRig") from None
        except grpc.RpcError as error:
            raise from_rpc_error(error, "ShowOnRig") from None
        return RigShow(call, first)

    def preview(self, rig: str, frame: str = "white", *, level: float = 0.5, square: int = 0, stripes: int = 0,
                pattern=None, png: bool = True) -> Preview:
        """One camera frame of ``rig`` (PreviewRig): under a show of the rig, of what it shows;
        otherwise ``frame`` is shown first. Levels, saturated fraction, focus measure,
        histogram, and the PNG bytes (saturated pixels red) unless ``png`` is False."""
        request = pb.PreviewRigRequest(rig=rig, frame=self._setup_frame(frame, level, square, stripes, pattern),
                                       without_png=not png)
        return Preview.from_proto(self._call("PreviewRig", request, timeout=None))

    def exposure(self, rig: str, *, find: bool = False, exposure_us: Optional[float] = None,
                 max_steps: Optional[int] = None) -> Exposure:
        """The camera's exposure (RigExposure): read it, set ``exposure_us``, or ``find`` it
        (white at 80-90 % of full scale, under 0.1 % saturated), with the line that keeps it."""
        request = pb.RigExposureRequest(rig=rig, find=find)
        if exposure_us is not None:
            request.exposure_us = exposure_us
        if max_steps is not None:
            request.max_steps = max_steps
        return Exposure.from_proto(self._call("RigExposure", request, timeout=None))

    def scan(self, rig: str, calibration: Union[Calibration, str], patterns: Patterns,
             decoder: DecoderArg = None, *, num_patterns: int = 0, return_images: bool = False,
             return_truth: bool = False, min_cos_incidence: Optional[float] = None,
             min_depth_m: Optional[float] = None, max_depth_m: Optional[float] = None,
             lit: Optional[dict] = None, consistency: Optional[dict] = None) -> ScanResult:
        """Scans: K captures of ``patterns`` on ``rig``, decode, triangulate through
        ``calibration`` (a Calibration, or the calibration file's text). ``lit`` and
        ``consistency``: the lit check's and the neighbourhood check's options by their
        API names (LitOptions, ConsistencyOptions: e.g. ``{"min_contrast_fraction": 0.4}``,
        ``{"max_jump": 8}``, ``{"disabled": True}``); unset, the daemon's defaults."""
        text = calibration.json if isinstance(calibration, Calibration) else calibration
        request = pb.ScanRequest(rig=rig, patterns=self._pattern_source(patterns, num_patterns),
                                 calibration_json=text, return_images=return_images, return_truth=return_truth,
                                 lit=pb.LitOptions(**(lit or {})),
                                 consistency=pb.ConsistencyOptions(**(consistency or {})))
        if decoder is not None:
            request.decoder.CopyFrom(self._decoder_source(decoder))
        for key, value in (("min_cos_incidence", min_cos_incidence), ("min_depth_m", min_depth_m),
                           ("max_depth_m", max_depth_m)):
            if value is not None:
                setattr(request.triangulation, key, value)
        r = self._call("Scan", request, timeout=None)
        g = r.geometry
        counts = {f.name: getattr(g.counts, f.name) for f in g.counts.DESCRIPTOR.fields}
        intrinsics = {f.name: getattr(g.camera, f.name) for f in g.camera.DESCRIPTOR.fields}
        images = np.stack([frame_array(f) for f in r.images]) if len(r.images) else None
        return ScanResult(depth=float_image(g.depth), points=np.array(g.points, dtype=np.float32).reshape(-1, 3),
                          point_pixels=np.array(g.point_pixels, dtype=np.int64), counts=counts,
                          intrinsics=intrinsics, intensity=float_image(r.intensity), column=float_image(r.column),
                          images=images, bit_depth=r.images[0].bit_depth if len(r.images) else 0,
                          truth_depth=float_image(r.truth_depth), capture_s=r.capture_s,
                          decode_s=r.decode_s, triangulate_s=r.triangulate_s,
                          black=frame_array(r.black_image) if r.HasField("black_image") else None,
                          white=frame_array(r.white_image) if r.HasField("white_image") else None,
                          normals=np.array(g.normals, dtype=np.float32).reshape(-1, 3) if len(g.normals) else None,
                          max_column_jump=r.max_column_jump)

    # ---- argument conversions -------------------------------------------------------

    @staticmethod
    def _pattern_source(patterns: Patterns, num_patterns: int = 0) -> pb.PatternSource:
        if isinstance(patterns, Session):
            return pb.PatternSource(session=pb.GetResultRequest(session_id=patterns.id))
        if isinstance(patterns, tuple) and len(patterns) == 2 and isinstance(patterns[0], Session):
            return pb.PatternSource(session=pb.GetResultRequest(session_id=patterns[0].id,
                                                                checkpoint_id=patterns[1] or ""))
        if isinstance(patterns, str):
            return pb.PatternSource(code=patterns, num_patterns=num_patterns)
        return pb.PatternSource(patterns=pattern_set(patterns))

    @staticmethod
    def _decoder_source(decoder: DecoderArg) -> pb.DecoderSource:
        if isinstance(decoder, Session):
            return pb.DecoderSource(session=pb.GetResultRequest(session_id=decoder.id))
        if isinstance(decoder, Decoder):
            return pb.DecoderSource(weights=decoder.proto)
        if isinstance(decoder, str):
            return pb.DecoderSource(spec=decoder)
        return pb.DecoderSource()


class RigShow:
    """A frame held on a rig by :meth:`Client.show`: ``holder`` names the hold (as the
    daemon's messages do), ``frame`` what is shown. ``stop()`` (or the end of a ``with``
    block) ends the call, and the daemon releases the rig."""

    def __init__(self, call, first: pb.ShowOnRigEvent):
        self._call = call
        self.holder = first.holder
        self.frame = first.frame
        self.timeout_s = first.timeout_s

    def __enter__(self) -> "RigShow":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        self._call.cancel()

    def wait(self) -> bool:
        """Blocks until the show ends; True when it ended at its timeout."""
        ended = False
        try:
            for event in self._call:
                ended = ended or event.ended
        except grpc.RpcError as error:
            if error.code() != grpc.StatusCode.CANCELLED:
                raise from_rpc_error(error, "ShowOnRig") from None
        return ended


class Session:
    """One tuning session of a :class:`Client` (by id; holds no state of its own).

    As a context manager (``with client.start(...) as session:``), leaving the
    block stops the session if it has not ended (StopSession writes a checkpoint
    first, and :meth:`restart` runs it on), so that an exception or an early
    ``break`` does not leave it holding the rig."""

    def __init__(self, client: Client, session_id: str):
        self.client = client
        self.id = session_id

    def __repr__(self) -> str:
        return f"Session({self.id!r})"

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        if not self.info().ended:
            try:
                self.stop()
            except FailedPrecondition:
                pass  # it ended between the two calls

    def _request(self) -> pb.SessionRequest:
        return pb.SessionRequest(session_id=self.id)

    def info(self) -> SessionInfo:
        """State, progress and metrics now (GetSession)."""
        return SessionInfo.from_proto(self.client._call("GetSession", self._request()))

    def pause(self) -> SessionInfo:
        """Pauses between iterations (PauseSession): the iteration in flight finishes
        first, and the reply is PAUSED at the iteration the session resumes at. After
        20 s of a long iteration the reply is still RUNNING, with the pause pending.
        FailedPrecondition when the session is not running or ended first."""
        return SessionInfo.from_proto(self.client._call("PauseSession", self._request()))

    def resume(self) -> SessionInfo:
        return SessionInfo.from_proto(self.client._call("ResumeSession", self._request()))

    def stop(self) -> SessionInfo:
        """Stops after writing a checkpoint; :meth:`restart` runs it on from there."""
        return SessionInfo.from_proto(self.client._call("StopSession", self._request()))

    def restart(self) -> SessionInfo:
        """Starts a created, stopped, interrupted or failed session again (StartSession): it
        continues from its last checkpoint."""
        return SessionInfo.from_proto(self.client._call("StartSession", self._request()))

    def delete(self) -> None:
        """Removes the session and its files (it must not be queued, running or paused)."""
        self.client._call("DeleteSession", self._request())

    def watch(self, from_iteration: int = 0, max_rate: Optional[float] = None,
              timeout: Optional[float] = None) -> Iterator[Event]:
        """Events as dataclasses (IterationEvent, MetricsEvent, StateEvent,
        CheckpointEvent, WarningEvent): first the recorded history from
        ``from_iteration`` (-1: live events only), then live ones until the session
        ends. ``max_rate``: live iteration events per second at most (default 10;
        0 = every one; the ones between are coalesced). ``timeout``: seconds for the
        whole stream; past it the loop raises DeadlineExceeded (the session runs
        on). Leaving the loop early cancels the stream."""
        request = pb.WatchSessionRequest(session_id=self.id, from_iteration=from_iteration)
        if max_rate is not None:
            request.max_iteration_rate_hz = max_rate
        for message in self.client._stream("WatchSession", request, timeout):
            event = event_from_proto(message)
            if event is not None:
                yield event

    def wait(self, timeout: Optional[float] = None) -> SessionInfo:
        """Blocks until the session is FINISHED, STOPPED or FAILED and returns its
        info (it does not raise for FAILED: look at ``.state`` and ``.error``).
        ``timeout`` seconds: DeadlineExceeded when it has not ended by then."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            info = self.info()
            if info.ended:
                return info
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise DeadlineExceeded(f"session {self.id} is still {info.state} after {timeout} s", call="wait")
            self._wait_for_state_event(remaining)

    def _wait_for_state_event(self, timeout: Optional[float]) -> None:
        """Follows live events until a state event, the stream's end or ``timeout``."""
        request = pb.WatchSessionRequest(session_id=self.id, from_iteration=-1, max_iteration_rate_hz=0.1)
        try:
            with closing(self.client._stream("WatchSession", request, timeout)) as messages:
                for message in messages:
                    if message.WhichOneof("event") == "state":
                        return
        except (DeadlineExceeded, Cancelled):
            pass

    def patterns(self, checkpoint: Optional[str] = None) -> np.ndarray:
        """The patterns, (K, N) float32 in [0, 1] (now, or at a checkpoint id "c-...")."""
        request = pb.GetResultRequest(session_id=self.id, checkpoint_id=checkpoint or "")
        return patterns_array(self.client._call("GetPatterns", request))

    def decoder(self, checkpoint: Optional[str] = None) -> Decoder:
        request = pb.GetResultRequest(session_id=self.id, checkpoint_id=checkpoint or "")
        return Decoder.from_proto(self.client._call("GetDecoder", request))

    def checkpoints(self) -> list:
        """(checkpoint_id, iteration) of each checkpoint, oldest first."""
        response = self.client._call("ListCheckpoints", self._request())
        return [(c.checkpoint_id, c.iteration) for c in response.checkpoints]
