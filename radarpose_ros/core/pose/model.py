"""The skeleton CNN at run time: an ONNX model with radarpose metadata, run by onnxruntime. No ROS import.

A model carries, in its ONNX ``metadata_props`` under ``radarpose``, a JSON
``ModelMetadata``: feature channels and map size, the normalisation learnt in
training, joint names and order, frame id, a data summary and metrics. A model
without it, or whose input or output does not match it, is refused with a
``ModelError`` that says what does not match.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Callable

import numpy as np

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.pose.features import (
    MAX_CONTEXT_S,
    FeatureSpec,
    centre_offsets,
    centred,
    empty_cells,
    encode,
    normalise,
    origin_channels,
    stack_context,
    stack_earlier,
    stored_and_derived,
)
from radarpose_ros.core.pose.height import HeightAdaptation
from radarpose_ros.core.pose.skeleton import JOINT_NAMES, NUM_JOINTS
from radarpose_ros.core.pose.smoothing import check_weight

METADATA_KEY = "radarpose"
PROVIDER_ALIASES = {"cpu": "CPUExecutionProvider", "cuda": "CUDAExecutionProvider",
                    "tensorrt": "TensorrtExecutionProvider"}


class ModelError(RadarposeError, ValueError):
    """The radar skeleton CNN (an .onnx with radarpose metadata) cannot be used; names the file and the mismatch.
    (The camera keypoint model's is ``core.camera.yolo_pose.KeypointModelError``.)"""


@dataclasses.dataclass
class ModelMetadata:
    channels: list[str]
    points: int
    side: int
    mean: list[float]
    std: list[float]
    joint_names: list[str]
    frame_id: str = "radar_link"
    window: int = 1  # consecutive clouds superimposed per sample (e.g. 3 for single-frame MARS clouds)
    centre_axes: str = ""  # "xy" / "xyz": those coordinates relative to the map's mean point (core.pose.features)
    kind: str = "points"  # core.pose.features: "points" (the study's map) or "views"
    bins: int = 0  # views: image rows
    # views: the input also holds the views of the window that ended this long before (s; 0: none), shifted
    # to the current centre (core.pose.features, "temporal context"): twice the channels.
    context_s: float = 0.0
    # Weight of the newest skeleton in the exponential average over the stream that pose_inference and
    # evaluate apply (core.pose.smoothing); 1: none.
    smoothing: float = 1.0
    # core.pose.height: {"intercept", "slope", "alpha"} of the height adaptation that pose_inference and evaluate
    # apply; empty: none.
    height_adaptation: dict = dataclasses.field(default_factory=dict)
    data_summary: dict = dataclasses.field(default_factory=dict)
    metrics: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, text: str) -> "ModelMetadata":
        """The metadata of a model's JSON; ValueError naming the first field that cannot be right."""
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError("the metadata is not a JSON object")
        fields = {f.name for f in dataclasses.fields(cls)}
        metadata = cls(**{k: v for k, v in data.items() if k in fields})
        metadata._check()
        return metadata

    def _check(self) -> None:
        def number(value) -> bool:
            return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)

        def whole(name: str, low: int) -> None:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"'{name}' must be a whole number of at least {low}, got {value!r}")

        if not isinstance(self.channels, list) or not self.channels or not all(isinstance(c, str) for c in self.channels):
            raise ValueError(f"'channels' must be a list of channel names, got {self.channels!r}")
        for name in ("mean", "std"):
            values = getattr(self, name)
            if (not isinstance(values, list) or len(values) != len(self.channels)
                    or not all(number(v) for v in values)):
                raise ValueError(f"'{name}' must be {len(self.channels)} finite numbers (one per channel), "
                                 f"got {values!r}")
        if not all(v > 0 for v in self.std):
            raise ValueError(f"'std' must be positive, got {self.std!r}")
        whole("window", 1)
        for name in ("points", "side", "bins"):
            whole(name, 0)
        if (not number(self.context_s) or not 0.0 <= self.context_s <= MAX_CONTEXT_S
                or (self.context_s and self.kind != "views")):
            raise ValueError(f"'context_s' must be 0 to {MAX_CONTEXT_S:g} s, and only for views, got {self.context_s!r}")
        if not number(self.smoothing) or not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"'smoothing' must be a number in (0, 1], got {self.smoothing!r}")
        if not isinstance(self.joint_names, list) or not all(isinstance(j, str) for j in self.joint_names):
            raise ValueError(f"'joint_names' must be a list of joint names, got {self.joint_names!r}")
        for name in ("frame_id", "centre_axes", "kind"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"'{name}' must be a string, got {getattr(self, name)!r}")
        fit = self.height_adaptation
        if not isinstance(fit, dict) or not all(number(fit[k]) for k in ("intercept", "slope", "alpha") if k in fit):
            raise ValueError(f"'height_adaptation' must give intercept, slope and alpha as numbers, got {fit!r}")

    @property
    def spec(self) -> FeatureSpec:
        if self.kind == "views":
            return FeatureSpec.views(tuple(self.channels), bins=self.bins)
        return FeatureSpec(points=self.points, side=self.side, channels=tuple(self.channels), kind=self.kind)


def resolve_providers(requested: list[str], available: list[str]) -> tuple[list[str], list[str]]:
    """(providers to use, requested ones that are not available); CPU is always the last resort."""
    wanted = [PROVIDER_ALIASES.get(p.lower(), p) for p in requested] or ["CPUExecutionProvider"]
    use = [p for p in wanted if p in available]
    missing = [p for p in wanted if p not in available]
    if "CPUExecutionProvider" not in use:
        use.append("CPUExecutionProvider")
    return use, missing


def provider_options(providers: list[str], tensorrt_cache: str = "", tensorrt_fp16: bool = False) -> list[dict]:
    """onnxruntime's options for each provider of ``providers`` (full names): the TensorRT provider gets an
    engine cache folder (built engines are kept there, so a restart does not rebuild them; '' = no cache)
    and FP16; the others none."""
    options = []
    for provider in providers:
        if provider == "TensorrtExecutionProvider":
            entry = {"trt_fp16_enable": "True" if tensorrt_fp16 else "False"}
            if tensorrt_cache:
                entry.update(trt_engine_cache_enable="True", trt_engine_cache_path=str(tensorrt_cache))
            options.append(entry)
        else:
            options.append({})
    return options


class PoseModel:
    def __init__(self, path: str | Path, providers: list[str] | None = None,
                 log: Callable[[str], None] | None = None, tensorrt_cache: str = "", tensorrt_fp16: bool = False):
        import onnxruntime as ort

        log = log or (lambda _: None)
        self.path = Path(path)
        if not self.path.is_file():
            raise ModelError(f"{self.path}: model file not found")
        use, missing = resolve_providers(providers or ["cpu"], ort.get_available_providers())
        if missing:
            log(f"execution providers {missing} are not available here; running on {use}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(self.path), options, providers=use,
                                                provider_options=provider_options(use, tensorrt_cache, tensorrt_fp16))
        except Exception as error:  # onnxruntime raises its own exception types for bad files
            raise ModelError(f"{self.path}: not a loadable ONNX model ({str(error).splitlines()[0][:200]})") from None
        self.providers = self.session.get_providers()
        props = self.session.get_modelmeta().custom_metadata_map
        if METADATA_KEY not in props:
            raise ModelError(f"{self.path}: no '{METADATA_KEY}' metadata; not a radarpose skeleton model "
                             "(train one with `radarpose train`)")
        try:
            self.metadata = ModelMetadata.from_json(props[METADATA_KEY])
            self.spec = self.metadata.spec
        except (ValueError, TypeError, KeyError) as error:
            raise ModelError(f"{self.path}: unreadable radarpose metadata ({error})") from None
        if self.metadata.joint_names != list(JOINT_NAMES):
            raise ModelError(f"{self.path}: joints {self.metadata.joint_names} are not the study's 13 in our order")
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1 or len(outputs) != 1:
            raise ModelError(f"{self.path}: needs one input and one output, has {len(inputs)} and {len(outputs)}")
        expected_in = list(self.input_shape)
        if list(inputs[0].shape[1:]) != expected_in:
            raise ModelError(f"{self.path}: input shape {inputs[0].shape} does not match its metadata "
                             f"[batch, {', '.join(map(str, expected_in))}]")
        if list(outputs[0].shape[1:]) != [NUM_JOINTS, 3]:
            raise ModelError(f"{self.path}: output shape {outputs[0].shape} is not [batch, 13, 3]")
        if len(self.metadata.mean) != len(self.spec.channels) or len(self.metadata.std) != len(self.spec.channels):
            raise ModelError(f"{self.path}: normalisation has {len(self.metadata.mean)} values for "
                             f"{len(self.spec.channels)} channels")
        try:
            check_weight(self.metadata.smoothing)
        except ValueError:
            raise ModelError(f"{self.path}: its smoothing weight {self.metadata.smoothing} is not in (0, 1]") from None
        try:
            self.height_adaptation = HeightAdaptation.from_dict(self.metadata.height_adaptation)
        except ValueError as error:
            raise ModelError(f"{self.path}: unusable height adaptation in its metadata ({error})") from None
        self._input = inputs[0].name
        self._mean = np.array(self.metadata.mean, dtype=np.float32)
        self._std = np.array(self.metadata.std, dtype=np.float32)

    @property
    def context_s(self) -> float:
        """How long before a window the earlier window of the model's temporal context ended (s; 0: none)."""
        return float(self.metadata.context_s)

    @property
    def input_shape(self) -> tuple[int, int, int]:
        """(channels, rows, columns) of the network's input: the features' own, twice the channels with context."""
        channels, rows, columns = self.spec.shape
        return (channels * (2 if self.context_s else 1), rows, columns)

    def features(self, cloud: np.ndarray) -> np.ndarray:
        """The normalised input map of one cloud (centred when the model is; a model with temporal context
        also takes an earlier one's: ``predict_encoded``)."""
        return self._features(cloud)[0]

    def encode(self, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(normalised map [C, H, W] of one cloud, the origin [3] its joints are relative to): what
        ``predict_encoded`` takes, and what a stream keeps for the temporal context (core.pose.features)."""
        return self._features(cloud)

    def _features(self, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(normalised input map, the origin the network's joints are relative to)."""
        raw, origin = encode(cloud, self.spec)
        if self.metadata.centre_axes:
            offset = centre_offsets(raw[None], self.spec.channels, self.metadata.centre_axes)
            raw, origin = centred(raw[None], self.spec.channels, offset)[0], origin + offset[0]
        return normalise(raw, self._mean, self._std), origin

    def predict(self, cloud: np.ndarray) -> np.ndarray:
        """[13, 3] joints in the model's frame for one cloud (a model with temporal context sees no earlier
        window: a stream's is ``predict_encoded``'s, as core.dsp.pipeline.PoseStage keeps it)."""
        return self.predict_encoded([self._features(cloud)])[0]

    def predict_many(self, clouds: list[np.ndarray], batch: int = 64) -> np.ndarray:
        """[N, 13, 3] joints of many clouds, the network run on batches (offline evaluation: the same
        numbers as ``predict`` one by one, a fraction of the time)."""
        return self.predict_encoded([self._features(cloud) for cloud in clouds], batch=batch)

    def predict_encoded(self, encoded: list[tuple[np.ndarray, np.ndarray]],
                        earlier: list[tuple[np.ndarray, np.ndarray] | None] | None = None,
                        batch: int = 64) -> np.ndarray:
        """[N, 13, 3] joints of windows already ``encode``d, each with, for a model with temporal context,
        the encoded earlier window (None: none, its channels empty, as at the start of a recording)."""
        if not encoded:
            return np.zeros((0, NUM_JOINTS, 3), dtype=np.float32)
        features = np.stack([f for f, _ in encoded])
        origins = np.stack([o for _, o in encoded]).astype(np.float32)
        if self.context_s:
            earlier = earlier or [None] * len(encoded)
            present = np.array([e is not None for e in earlier])
            before = np.stack([e[0] if e is not None else f for e, f in zip(earlier, features)])
            before_origins = np.stack([e[1] if e is not None else o for e, o in zip(earlier, origins)])
            features = stack_context(features, origins, before, before_origins, present,
                                     empty_cells(self._mean, self._std))
        out = [self.predict_features(features[i:i + batch]) for i in range(0, len(features), batch)]
        return np.concatenate(out) + origins[:, None, :]

    def predict_maps(self, maps: np.ndarray, origins: np.ndarray, channels: tuple[str, ...],
                     batch: int = 256, which: np.ndarray | None = None,
                     earlier: np.ndarray | None = None) -> np.ndarray:
        """[n, 13, 3] joints of stored input maps (a dataset's features [N, C, H, W] with channels ``channels``,
        not normalised, and their origins [N, 3]), of the samples ``which`` (default all): the model's channels
        are taken from the maps (which may hold more) and those it derives from the origin are added, as
        training assembles them (``stored_and_derived``), then normalised and run in batches. A model with
        temporal context needs ``earlier`` [N], each sample's earlier window as an index into ``maps`` (-1: none; core.pose.features.context_indices)."""
        layout = stored_and_derived(self.metadata.channels, channels)
        if layout is None:
            raise ModelError(f"{self.path}: reads channels {self.metadata.channels}, the maps have {list(channels)}")
        stored, extra = layout
        pick = None if stored == tuple(channels) else [list(channels).index(c) for c in stored]
        if self.context_s and earlier is None:
            raise ModelError(f"{self.path}: has temporal context ({self.context_s} s): give each map's earlier window")
        which = np.arange(len(maps)) if which is None else np.asarray(which)

        def prepared(idx: np.ndarray) -> np.ndarray:
            part, where = np.asarray(maps[idx], dtype=np.float32), origins[idx]
            if pick is not None:
                part = part[:, pick]
            if extra:
                derived = origin_channels(where, extra)[:, :, None, None]
                part = np.concatenate([part, np.broadcast_to(derived, derived.shape[:2] + part.shape[2:])], axis=1)
            return normalise(part, self._mean, self._std)

        empty = empty_cells(self._mean, self._std)
        out = []
        for start in range(0, len(which), batch):
            idx = which[start:start + batch]
            features = stack_earlier(prepared, idx, earlier if self.context_s else None, origins, empty)
            out.append(self.predict_features(features) + origins[idx][:, None, :])
        return np.concatenate(out) if out else np.zeros((0, NUM_JOINTS, 3), np.float32)

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        """[N, 13, 3] network outputs for normalised features [N, C, H, W] (relative to each map's
        origin: ``predict`` adds it back)."""
        return self.session.run(None, {self._input: np.ascontiguousarray(features, dtype=np.float32)})[0]
