"""Plain results of the API: dataclasses and NumPy arrays, no protobuf needed.

Arrays follow the daemon's conventions (proto/sltune/v1/tuner.proto): images
are (H, W), row-major; columns are projector columns; NaN marks "no value"
(undecided pixels, no ground truth, no point).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from ._messages import message_dataclass
from .v1 import tuner_pb2 as pb
from .v1 import version_pb2

PathLike = Union[str, "os.PathLike[str]"]


def state_name(state: int) -> str:
    """``SESSION_STATE_FINISHED`` -> ``"FINISHED"``."""
    return pb.SessionState.Name(state).removeprefix("SESSION_STATE_")


ENDED_STATES = frozenset({"FINISHED", "STOPPED", "FAILED"})

# ---- the daemon, its rigs and their costs: the messages' own fields ----------------

VersionInfo = message_dataclass(version_pb2.VersionInfo, "The daemon's release and the API it speaks (GetVersion).")
RigInfo = message_dataclass(pb.RigInfo, "A rig the daemon can use: geometry, state, holder, capabilities (GetRig).")
DiscoveredCamera = message_dataclass(pb.DiscoveredCamera, "A camera on the daemon's host (ListRigs with discovery).")
RigDiscovery = message_dataclass(pb.ListRigsResponse, "The rigs, the host's cameras, and the backends that could "
                                 "not look (ListRigs with discover_cameras).", name="RigDiscovery")
RigCheckReport = message_dataclass(pb.RigCheckReport, "What a rig check measured: rate, latency, levels, noise, "
                                   "the Jacobian's column support, and plain-language warnings (CheckRig).")
CostEstimate = message_dataclass(pb.CostEstimate, "A session's cost before it runs: captures by phase, rig and "
                                 "compute seconds (EstimateCost).")
CostReport = message_dataclass(pb.EstimateCostResponse, "EstimateCost's answer: ``cost`` (a CostEstimate), "
                               "``resolved_spec`` (the TuningSpec message the session would run) and ``rig``.",
                               name="CostReport")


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

    def save(self, path: PathLike) -> None:
        """Writes the JSON file `sltune decoder get -o` writes (DecoderWeights' proto3
        JSON), which ``--decoder FILE`` and :meth:`load` read."""
        from google.protobuf import json_format  # noqa: PLC0415
        text = json_format.MessageToJson(self.proto, preserving_proto_field_name=True,
                                         including_default_value_fields=True, indent=1)
        with open(path, "w", encoding="utf-8") as out:
            out.write(text + "\n")

    @staticmethod
    def load(path: PathLike) -> "Decoder":
        from google.protobuf import json_format  # noqa: PLC0415
        with open(path, encoding="utf-8") as source:
            return Decoder.from_proto(json_format.Parse(source.read(), pb.DecoderWeights()))


def float_image(image: pb.FloatImage) -> Optional[np.ndarray]:
    """(H, W) float32, or None when the message is empty."""
    if image.width <= 0 or image.height <= 0:
        return None
    return np.array(image.values, dtype=np.float32).reshape(image.height, image.width)


def patterns_array(patterns: pb.PatternSet) -> np.ndarray:
    """(K, N) float32: row k is pattern k, column n projector column n."""
    return np.array(patterns.values, dtype=np.float32).reshape(patterns.num_patterns, patterns.num_columns)


PATTERN_FILE_FORMAT = "sltune-patterns"  # docs/pattern-format.md; `sltune patterns get` writes it


def save_patterns(path: PathLike, patterns: np.ndarray, **provenance) -> None:
    """Writes (K, N) patterns as docs/pattern-format.md's JSON, the file `sltune
    patterns get` writes and ``--patterns FILE`` reads; each value as the shortest
    text that reads back as the same float32. ``provenance``: session_id,
    iteration, checkpoint_id, rig, decoder."""
    array = np.asarray(patterns, dtype=np.float32)
    if array.ndim != 2:
        raise ValueError(f"patterns: expected a (K, N) array, got shape {array.shape}")
    known = ("session_id", "iteration", "checkpoint_id", "rig", "decoder")
    unknown = sorted(set(provenance) - set(known))
    if unknown:
        raise TypeError(f"save_patterns(): unknown field {unknown[0][:40]!r}; the provenance fields are "
                        + ", ".join(known))
    lines = ["{", f'  "format": "{PATTERN_FILE_FORMAT}",', '  "version": 1,',
             f'  "num_patterns": {array.shape[0]},', f'  "num_columns": {array.shape[1]},']
    for key in known:
        default = 0 if key == "iteration" else ""
        lines.append(f'  "{key}": {json.dumps(provenance.get(key, default))},')
    rows = ["    [" + ", ".join(np.format_float_positional(v, unique=True, trim="-") for v in row) + "]"
            for row in array]
    lines += ['  "patterns": [', ",\n".join(rows), "  ]", "}"]
    with open(path, "w", encoding="utf-8") as out:
        out.write("\n".join(lines) + "\n")


def load_patterns(path: PathLike) -> np.ndarray:
    """(K, N) float32 from a docs/pattern-format.md JSON file (ValueError naming
    what is wrong otherwise)."""
    with open(path, encoding="utf-8") as source:
        document = json.load(source)
    if not isinstance(document, dict) or document.get("format") != PATTERN_FILE_FORMAT:
        raise ValueError(f"{os.fspath(path)[:80]}: format: expected {PATTERN_FILE_FORMAT!r}")
    array = np.asarray(document.get("patterns"), dtype=np.float32)
    k, n = document.get("num_patterns"), document.get("num_columns")
    if array.ndim != 2 or array.shape != (k, n):
        raise ValueError(f"{os.fspath(path)[:80]}: patterns: expected num_patterns x num_columns = {k} x {n} "
                         f"values, got shape {array.shape}")
    return array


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
    counts: dict                        # pixels, points, unlit, inconsistent, undecided, grazing, ... (ScanCounts)
    intrinsics: dict                    # width, height, fx, fy, cx, cy of the calibration's camera
    intensity: np.ndarray               # (H, W) the texture, [0, 1]: the white frame (else the captures' mean)
    column: np.ndarray                  # (H, W) sub-column projector column as decoded, NaN = undecided
    images: Optional[np.ndarray]        # (K, H, W) the captures (return_images), uint8 or uint16
    bit_depth: int                      # the captures' significant bits (0 without return_images)
    truth_depth: Optional[np.ndarray]   # (H, W) the simulator's depth (return_truth)
    capture_s: float
    decode_s: float
    triangulate_s: float
    # return_images with the lit check: its black and white frames (H, W), as the captures
    black: Optional[np.ndarray] = None
    white: Optional[np.ndarray] = None
    # (M, 3) each point's normal from the daemon (unit, facing the camera; 0 0 0 where
    # its neighbours do not tell); None from a daemon that sends none
    normals: Optional[np.ndarray] = None
    # the neighbourhood check's jump in projector columns (0: no check)
    max_column_jump: float = 0.0

    def point_grey(self) -> np.ndarray:
        """(M,) uint8: each point's grey from the texture, as `sltune scan`'s
        cloud.ply colours it (0 for no or negative intensity, 255 at full scale)."""
        if self.intensity is None:
            return np.full(len(self.points), 255, dtype=np.uint8)
        values = self.intensity.ravel()[self.point_pixels].astype(np.float32)
        grey = np.rint(np.clip(np.nan_to_num(values, nan=0.0), 0.0, 1.0) * np.float32(255.0))
        return grey.astype(np.uint8)

    def save_ply(self, path: PathLike) -> None:
        """Writes the points as `sltune scan`'s cloud.ply: binary little-endian PLY,
        float x y z in metres (camera frame), float nx ny nz (the daemon's normals, when it
        sent them), uchar red green blue = the point's grey."""
        normals = self.normals is not None and len(self.normals) == len(self.points)
        fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")] if normals else []
        vertex = np.empty(len(self.points), dtype=fields + [("red", "u1"), ("green", "u1"), ("blue", "u1")])
        for axis, name in enumerate("xyz"):
            vertex[name] = self.points[:, axis]
            if normals:
                vertex["n" + name] = self.normals[:, axis]
        grey = self.point_grey()
        vertex["red"], vertex["green"], vertex["blue"] = grey, grey, grey
        header = ("ply\nformat binary_little_endian 1.0\ncomment sltune scan: camera frame, metres\n"
                  f"element vertex {len(vertex)}\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  + ("property float nx\nproperty float ny\nproperty float nz\n" if normals else "")
                  + "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n")
        with open(path, "wb") as out:
            out.write(header.encode("ascii"))
            out.write(vertex.tobytes())

    def to_open3d(self):
        """The points as an ``open3d.geometry.PointCloud`` (colours: the grey), where
        Open3D is importable (it is not a dependency of this package)."""
        try:
            import open3d  # noqa: PLC0415 (optional)
        except ImportError as error:
            raise ImportError("to_open3d() needs Open3D (pip install open3d); save_ply() needs nothing") from error
        cloud = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(self.points.astype(np.float64)))
        grey = self.point_grey().astype(np.float64) / 255.0
        cloud.colors = open3d.utility.Vector3dVector(np.repeat(grey[:, None], 3, axis=1))
        if self.normals is not None and len(self.normals) == len(self.points):
            cloud.normals = open3d.utility.Vector3dVector(self.normals.astype(np.float64))
        return cloud


@dataclass(frozen=True)
class Calibration:
    """A rig's calibration (docs/calibration.md); ``save()`` writes the file
    `sltune calibrate` writes, which `sltune scan --calibration` and :meth:`load` read."""
    json: str
    camera_rms_px: float
    projector_rms_px: float
    stereo_rms_px: float
    baseline_m: float
    poses_used: int
    corners_used: int

    def save(self, path: PathLike) -> None:
        with open(path, "w", encoding="utf-8") as out:
            out.write(self.json)

    @staticmethod
    def load(path: PathLike) -> str:
        """A calibration file's text, as :meth:`Client.scan` takes it."""
        with open(path, encoding="utf-8") as source:
            return source.read()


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
