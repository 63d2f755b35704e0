"""Plain results of the API: dataclasses and NumPy arrays, no protobuf needed.

Arrays follow the daemon's conventions (proto/sltune/v1/tuner.proto): images
are (H, W), row-major; columns are projector columns; NaN marks "no value"
(undecided pixels, no ground truth, no point).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .v1 import tuner_pb2 as pb


def state_name(state: int) -> str:
    """``SESSION_STATE_FINISHED`` -> ``"FINISHED"``."""
    return pb.SessionState.Name(state).removeprefix("SESSION_STATE_")


ENDED_STATES = frozenset({"FINISHED", "STOPPED", "FAILED"})


@dataclass(frozen=True)
class Metrics:
    """Decoding scores on pixels with ground truth (fractions in [0, 1], errors in columns)."""
    valid_pixels: int
    decided_pixels: int
    exact: float
    within1: float
    within2: float
    mean_abs_error: float
    rms_error: float
    undecided: float

    @staticmethod
    def from_proto(m: pb.Metrics) -> "Metrics":
        return Metrics(m.valid_pixels, m.decided_pixels, m.exact, m.within1, m.within2,
                       m.mean_abs_error, m.rms_error, m.undecided)


@dataclass(frozen=True)
class Event:
    """Common to every event of :meth:`Session.watch`."""
    sequence: int
    unix_ms: int
    live: bool  # False while the history is replayed


@dataclass(frozen=True)
class IterationEvent(Event):
    iteration: int        # 0-based index of the iteration just done
    loss: float
    learning_rate: float
    tau: float
    captures: int         # camera images so far
    eta_s: float          # seconds to finish, the daemon's estimate (core/eta.h); 0 = unknown
    coalesced: int        # iteration events merged into this one for this watcher
    rollbacks: int


@dataclass(frozen=True)
class MetricsEvent(Event):
    iteration: int
    metrics: Metrics      # on the rig's held-out rows


@dataclass(frozen=True)
class StateEvent(Event):
    state: str            # "RUNNING", "FINISHED", ...
    reason: str


@dataclass(frozen=True)
class CheckpointEvent(Event):
    iteration: int
    checkpoint_id: str


@dataclass(frozen=True)
class WarningEvent(Event):
    message: str


def event_from_proto(e: pb.SessionEvent) -> Optional[Event]:
    """The dataclass of one SessionEvent; None for a kind this client does not know."""
    base = dict(sequence=e.sequence, unix_ms=e.unix_ms, live=e.live)
    kind = e.WhichOneof("event")
    if kind == "iteration":
        it = e.iteration
        return IterationEvent(**base, iteration=it.iteration, loss=it.loss, learning_rate=it.learning_rate,
                              tau=it.tau, captures=it.captures, eta_s=it.eta_s, coalesced=e.coalesced,
                              rollbacks=it.rollbacks)
    if kind == "metrics":
        return MetricsEvent(**base, iteration=e.metrics.iteration, metrics=Metrics.from_proto(e.metrics.heldout))
    if kind == "state":
        return StateEvent(**base, state=state_name(e.state.state), reason=e.state.reason)
    if kind == "checkpoint":
        return CheckpointEvent(**base, iteration=e.checkpoint.iteration, checkpoint_id=e.checkpoint.checkpoint_id)
    if kind == "warning":
        return WarningEvent(**base, message=e.warning)
    return None


@dataclass(frozen=True)
class SessionInfo:
    """A session as the daemon last described it (GetSession)."""
    id: str
    name: str
    rig: str
    state: str
    state_reason: str
    error: str
    iteration: int
    total_iterations: int
    last_loss: float
    captures: int
    elapsed_s: float
    eta_s: float
    last_metrics: Optional[Metrics]
    warning: str
    proto: pb.Session = field(repr=False, compare=False)  # every field, e.g. resolved_spec

    @staticmethod
    def from_proto(s: pb.Session) -> "SessionInfo":
        metrics = Metrics.from_proto(s.last_metrics) if s.last_metrics.valid_pixels > 0 else None
        return SessionInfo(s.id, s.name, s.rig, state_name(s.state), s.state_reason, s.error, s.iteration,
                           s.total_iterations, s.last_loss, s.captures, s.elapsed_s, s.eta_s, metrics,
                           s.warning, s)

    @property
    def ended(self) -> bool:
        return self.state in ENDED_STATES


@dataclass(frozen=True)
class Decoder:
    """A decoder kind and its weights (core/decoder.h); ``params`` is empty for ZNCC_p."""
    kind: str
    num_patterns: int
    neighborhood: int
    params: np.ndarray                  # float32
    layout: dict                        # block name -> offset into params
    proto: pb.DecoderWeights = field(repr=False, compare=False)

    @staticmethod
    def from_proto(d: pb.DecoderWeights) -> "Decoder":
        return Decoder(d.kind, d.num_patterns, d.neighborhood, np.array(d.params, dtype=np.float32),
                       dict(d.layout), d)


def float_image(image: pb.FloatImage) -> Optional[np.ndarray]:
    """(H, W) float32, or None when the message is empty."""
    if image.width <= 0 or image.height <= 0:
        return None
    return np.array(image.values, dtype=np.float32).reshape(image.height, image.width)


def patterns_array(patterns: pb.PatternSet) -> np.ndarray:
    """(K, N) float32: row k is pattern k, column n projector column n."""
    return np.array(patterns.values, dtype=np.float32).reshape(patterns.num_patterns, patterns.num_columns)


def pattern_set(patterns: np.ndarray) -> pb.PatternSet:
    """A (K, N) array of values in [0, 1] as a PatternSet (the daemon checks the ranges)."""
    array = np.asarray(patterns, dtype=np.float32)
    if array.ndim != 2:
        raise ValueError(f"patterns: expected a (K, N) array, got shape {array.shape}")
    return pb.PatternSet(num_patterns=array.shape[0], num_columns=array.shape[1], values=array.ravel().tolist())


def frame(image: np.ndarray, bit_depth: Optional[int] = None) -> pb.Frame:
    """One camera image (H, W): uint8 (GRAY8), uint16 (GRAY16_LE, ``bit_depth`` bits used,
    default 16) or float32 in [0, 1] (GRAY32F_LE)."""
    array = np.asarray(image)
    if array.ndim != 2:
        raise ValueError(f"images: each image must be (H, W), got shape {array.shape}")
    height, width = array.shape
    if array.dtype == np.uint8:
        return pb.Frame(width=width, height=height, bit_depth=8, format=pb.PIXEL_FORMAT_GRAY8,
                        data=np.ascontiguousarray(array).tobytes())
    if array.dtype == np.uint16:
        return pb.Frame(width=width, height=height, bit_depth=bit_depth or 16, format=pb.PIXEL_FORMAT_GRAY16_LE,
                        data=np.ascontiguousarray(array, dtype="<u2").tobytes())
    if array.dtype == np.float32:
        return pb.Frame(width=width, height=height, format=pb.PIXEL_FORMAT_GRAY32F_LE,
                        data=np.ascontiguousarray(array, dtype="<f4").tobytes())
    raise ValueError(f"images: dtype {array.dtype} is not one of uint8, uint16, float32")


def frame_array(f: pb.Frame) -> np.ndarray:
    """(H, W) uint8, uint16 or float32, as the frame holds it."""
    dtype = {pb.PIXEL_FORMAT_GRAY8: np.uint8, pb.PIXEL_FORMAT_GRAY16_LE: np.dtype("<u2"),
             pb.PIXEL_FORMAT_GRAY32F_LE: np.dtype("<f4")}.get(f.format)
    if dtype is None:
        raise ValueError(f"frame: unknown pixel format {f.format}")
    return np.frombuffer(f.data, dtype=dtype).reshape(f.height, f.width).copy()


@dataclass(frozen=True)
class EvaluateResult:
    metrics: Metrics
    truth: str                          # "simulator" or "through-the-rig"
    error: Optional[np.ndarray]         # (H, W) |d - g| columns, NaN where no truth or undecided (return_maps)
    disparity: Optional[np.ndarray]     # (H, W) d - x columns, NaN where undecided (return_maps)
    patterns: np.ndarray                # (K, N) what was projected
    decoder: Decoder                    # what decoded
    capture_s: float
    decode_s: float


@dataclass(frozen=True)
class ScanResult:
    depth: np.ndarray                   # (H, W) metres along the camera's z, NaN = no point
    points: np.ndarray                  # (M, 3) x y z metres, camera frame (x right, y down, z forward)
    point_pixels: np.ndarray            # (M,) y * W + x of each point
    counts: dict                        # pixels, points, unlit, undecided, grazing, behind, ... (ScanCounts)
    intrinsics: dict                    # width, height, fx, fy, cx, cy of the calibration's camera
    intensity: np.ndarray               # (H, W) mean of the K captures, [0, 1]
    column: np.ndarray                  # (H, W) sub-column projector column, NaN = undecided
    images: Optional[np.ndarray]        # (K, H, W) the captures (return_images), uint8 or uint16
    bit_depth: int                      # the captures' significant bits (0 without return_images)
    truth_depth: Optional[np.ndarray]   # (H, W) the simulator's depth (return_truth)
    capture_s: float
    decode_s: float
    triangulate_s: float
    # return_images with the lit check: its black and white frames (H, W), as the captures
    black: Optional[np.ndarray] = None
    white: Optional[np.ndarray] = None


@dataclass(frozen=True)
class Calibration:
    """A rig's calibration (docs/calibration.md); write ``json`` to a file as is."""
    json: str
    camera_rms_px: float
    projector_rms_px: float
    stereo_rms_px: float
    baseline_m: float
    poses_used: int
    corners_used: int


@dataclass(frozen=True)
class Preview:
    """One camera frame of a rig being set up (PreviewRig). Levels are fractions of full
    scale; ``focus`` is the variance of the Laplacian over the lit area (higher is sharper)."""
    width: int
    height: int
    bit_depth: int
    png: bytes
    histogram: np.ndarray  # int64 counts of equal bins over [0, 1]
    black_level: float
    white_level: float
    saturated_fraction: float
    lit_fraction: float
    focus: float
    mean: float
    shown: str

    @staticmethod
    def from_proto(r: pb.PreviewRigResponse) -> "Preview":
        return Preview(r.width, r.height, r.bit_depth, bytes(r.png), np.array(r.histogram, dtype=np.int64),
                       r.black_level, r.white_level, r.saturated_fraction, r.lit_fraction, r.focus, r.mean,
                       r.shown)


@dataclass(frozen=True)
class Exposure:
    """A camera's exposure in microseconds (RigExposure), its range, and ``keep``: the spec
    field or scene-file line that makes it the rig's; after a search, its last levels and
    every exposure tried as (exposure_us, white_level, saturated_fraction)."""
    exposure_us: float
    min_us: float
    max_us: float
    keep: str
    white_level: float = 0.0
    saturated_fraction: float = 0.0
    steps: tuple = ()

    @staticmethod
    def from_proto(r: pb.RigExposureResponse) -> "Exposure":
        return Exposure(r.exposure_us, r.min_us, r.max_us, r.keep, r.white_level, r.saturated_fraction,
                        tuple((s.exposure_us, s.white_level, s.saturated_fraction) for s in r.steps))
