"""The dataset format for the skeleton CNN, and building it from bags. No ROS import.

A dataset is one ``.npz`` file (read with ``allow_pickle=False``):

| array | shape, type | meaning |
|---|---|---|
| ``features`` | [N, C, H, W] float32 | the CNN input of each sample (core.pose.features, un-normalised): [C, 8, 8] or [C, 16, 16] point maps, [C, 32, 64] views |
| ``joints`` | [N, 13, 3] float32 | ground-truth joints in radar_link, m |
| ``valid`` | [N, 13] bool | ground-truth joint present (confidence > 0) |
| ``groups`` | [N] int32 | recording / subject of each sample (splits never cut a group) |
| ``stamps_ns`` | [N] int64 | time of each sample |
| ``labels`` | [N] str (unicode) | pose label, '' when unknown |
| ``channels`` | [C] str | the feature channels (x, y, z, intensity[, velocity]; views: count, intensity, velocity) |
| ``kind`` | [] str | "points" or "views" (core.pose.features); absent in older files: "points" |
| ``origins`` | [N, 3] float32 | the point each sample's features are relative to (zero for point maps); the model predicts joints relative to it |

A sample pairs a point-cloud message (a window of frames, as /radar/points carries)
with the ground-truth skeleton nearest in time, within ``max_slop_s``.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from radarpose_ros.core.dsp.pointcloud import CLOUD_DTYPE, OPTIONAL_FIELDS, points_from_cloud_message
from radarpose_ros.core.npz import read_npz
from radarpose_ros.core.pose.features import FeatureSpec, context_indices, encode
from radarpose_ros.core.pose.skeleton import NUM_JOINTS, skeleton_arrays
from radarpose_ros.core.timesync import nearest_in_time
from radarpose_ros.offline.bags import read_messages, stamp_ns
from radarpose_ros.topics import Topic


@dataclasses.dataclass
class Dataset:
    features: np.ndarray
    joints: np.ndarray
    valid: np.ndarray
    groups: np.ndarray
    stamps_ns: np.ndarray
    labels: np.ndarray
    channels: tuple[str, ...]
    kind: str = "points"
    origins: np.ndarray | None = None  # [N, 3]; None: all zero

    def __post_init__(self):
        if self.origins is None:
            self.origins = np.zeros((len(self.features), 3), dtype=np.float32)

    def __len__(self) -> int:
        return len(self.features)

    def earlier_windows(self, context_s: float) -> np.ndarray | None:
        """[N] each sample's earlier window for a temporal context of ``context_s`` (an index, -1: none;
        core.pose.features.context_indices), or None for no context (0)."""
        if context_s <= 0:
            return None
        pairs = np.stack([self.groups.astype(np.int64), self.stamps_ns.astype(np.int64)], axis=1)
        if len(np.unique(pairs, axis=0)) < len(pairs):
            raise ValueError("temporal context needs one sample per stamp of a recording: this dataset has several "
                             "(a session of several people); train it without --context")
        return context_indices(self.groups, self.stamps_ns, context_s)

    @property
    def spec(self) -> FeatureSpec:
        """The feature specification the maps were made with."""
        if self.kind == "views":
            return FeatureSpec.views(self.channels, bins=self.features.shape[2])
        side = self.features.shape[2]
        return FeatureSpec(points=side * side, side=side, channels=self.channels)

    def save(self, path: str | Path) -> Path:
        """Write the .npz (``dataset_path`` says where); returns the file written."""
        path = dataset_path(path)
        np.savez_compressed(path, features=self.features, joints=self.joints, valid=self.valid, groups=self.groups,
                            stamps_ns=self.stamps_ns, labels=self.labels.astype(str),
                            channels=np.array(self.channels, dtype=str), kind=np.array(self.kind),
                            origins=self.origins.astype(np.float32))
        return path

    REQUIRED = ("features", "joints", "valid", "groups", "stamps_ns", "labels", "channels")

    @classmethod
    def load(cls, path: str | Path) -> "Dataset":
        """A dataset written by ``save``; ValueError naming the file and the cause for anything else."""
        path = Path(path)
        data = read_npz(path, cls.REQUIRED, "radarpose dataset")  # NpzError, a ValueError, for anything else
        kind = str(data["kind"]) if "kind" in data else "points"
        origins = data.get("origins")
        arrays = [data[key] for key in cls.REQUIRED]
        lengths = {key: len(a) if a.ndim else -1 for key, a in zip(cls.REQUIRED[:6], arrays)}
        if len(set(lengths.values())) != 1 or arrays[0].ndim != 4 or arrays[1].shape[1:] != (NUM_JOINTS, 3):
            raise ValueError(f"{path}: a dataset whose arrays do not fit together (samples per array: "
                             f"{lengths}; features {arrays[0].shape}, joints {arrays[1].shape})")
        if not len(arrays[0]):
            raise ValueError(f"{path}: an empty dataset (no samples)")
        try:
            return cls(*arrays[:6], tuple(str(c) for c in arrays[6]), kind, origins)
        except (ValueError, TypeError, IndexError) as error:
            raise ValueError(f"{path}: a dataset whose arrays do not fit together ({error})") from None

    def subset(self, index: np.ndarray) -> "Dataset":
        return Dataset(self.features[index], self.joints[index], self.valid[index], self.groups[index],
                       self.stamps_ns[index], self.labels[index], self.channels, self.kind, self.origins[index])

    def with_channels(self, channels: tuple[str, ...]) -> "Dataset":
        """The dataset with only these of its stored channels, in this order (ValueError for one it lacks)."""
        channels = tuple(channels)
        if channels == self.channels:
            return self
        missing = [c for c in channels if c not in self.channels]
        if missing or not channels:
            raise ValueError(f"the dataset has channels {','.join(self.channels)}, not {','.join(missing)}")
        index = [self.channels.index(c) for c in channels]
        return dataclasses.replace(self, features=np.ascontiguousarray(self.features[:, index]), channels=channels)

    def with_features_dtype(self, dtype) -> "Dataset":
        """The dataset with its feature maps held as ``dtype`` (float16: half the memory of float32; training
        normalises every batch in float32, InputAssembler)."""
        dtype = np.dtype(dtype)
        if dtype.kind != "f":
            raise ValueError(f"feature maps are floating point, not {dtype}")
        if self.features.dtype == dtype:
            return self
        return dataclasses.replace(self, features=self.features.astype(dtype))

    ARRAYS = REQUIRED[:6] + ("origins",)  # the per-sample arrays

    @classmethod
    def concatenate(cls, parts: list["Dataset"]) -> "Dataset":
        """The parts as one dataset, in order. The list is emptied as its parts are copied, so that each
        part's arrays are released once copied (when nothing else holds them): combining hundreds of
        sessions needs about one copy of them in memory, not two."""
        kinds = {(p.kind, p.channels, p.features.shape[1:]) for p in parts}
        if len(kinds) > 1:
            raise ValueError(f"datasets of different features cannot be combined: {sorted(map(str, kinds))}")
        if not parts:
            raise ValueError("no datasets to combine")
        total = sum(len(p) for p in parts)
        channels, kind = parts[0].channels, parts[0].kind
        # np.empty's pages are only taken as they are written: memory grows as each part is copied in
        combined = {name: np.empty((total,) + getattr(parts[0], name).shape[1:],
                                   np.result_type(*(getattr(p, name) for p in parts))) for name in cls.ARRAYS}
        start = 0
        while parts:
            part = parts.pop(0)
            for name, array in combined.items():
                array[start:start + len(part)] = getattr(part, name)
            start += len(part)
        del part
        return cls(**combined, channels=channels, kind=kind)


def dataset_path(path: str | Path) -> Path:
    """Where a dataset named ``path`` is written: with ``.npz`` added when it has no such suffix (as NumPy
    does). ValueError for a folder, or a folder that does not exist."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder; a dataset is a file (for example {path / 'dataset.npz'})")
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if not path.parent.is_dir():
        raise ValueError(f"{path.parent} does not exist: the dataset {path.name} cannot be written there")
    return path


def cloud_from_message(msg) -> np.ndarray:
    """A float32 array of CLOUD_DTYPE's fields, then the OPTIONAL_FIELDS the message has (micro_motion,
    frame_age), from a PointCloud2 of any layout that has our fields (ValueError otherwise)."""
    points = points_from_cloud_message(msg, CLOUD_DTYPE.names, optional=OPTIONAL_FIELDS)
    dtype = np.dtype([(name, "<f4") for name in points.dtype.names])
    return points.astype(dtype) if points.dtype != dtype else points


def dataset_from_bag(path: str | Path, spec: FeatureSpec = FeatureSpec(), group: int = 0,
                     points_topic: str = Topic.POINTS, truth_topic: str = Topic.TRUTH,
                     max_slop_s: float = 0.05, window: int = 1) -> Dataset:
    """Pair every cloud with the nearest ground-truth skeleton within ``max_slop_s``.

    ``window`` > 1 superimposes each cloud with the ``window - 1`` clouds before it
    (for single-frame clouds such as MARS's; our /radar/points already carries 9 frames).
    """
    clouds, truths = [], []
    for topic, _, msg in read_messages(path, (points_topic, truth_topic)):
        if topic == points_topic:
            clouds.append((stamp_ns(msg.header), cloud_from_message(msg)))
        else:
            try:
                joints, confidence = skeleton_arrays(msg)
            except ValueError:
                continue  # not a skeleton of our layout: nothing to train on
            truths.append((stamp_ns(msg.header), joints.astype(np.float32), confidence > 0, msg.pose_label))
    if not clouds or not truths:
        raise ValueError(f"{path}: needs both {points_topic} and {truth_topic} messages")
    if window > 1:
        clouds = [(stamp, np.concatenate([c for _, c in clouds[max(0, i - window + 1):i + 1]]))
                  for i, (stamp, _) in enumerate(clouds)]
    match = nearest_in_time([t[0] for t in truths], [stamp for stamp, _ in clouds], max_slop_s)
    features, origins, joints, valid, stamps, labels = [], [], [], [], [], []
    for (stamp, cloud), k in zip(clouds, match):
        if k < 0:
            continue
        _, skeleton, present, label = truths[k]
        feature, origin = encode(cloud, spec)
        features.append(feature)
        origins.append(origin)
        joints.append(skeleton)
        valid.append(present)
        stamps.append(stamp)
        labels.append(label)
    n = len(features)
    return Dataset(np.array(features, dtype=np.float32).reshape(n, *spec.shape), np.array(joints, dtype=np.float32),
                   np.array(valid, dtype=bool).reshape(n, NUM_JOINTS), np.full(n, group, dtype=np.int32),
                   np.array(stamps, dtype=np.int64), np.array(labels, dtype=str), spec.channels, spec.kind,
                   np.array(origins, dtype=np.float32).reshape(n, 3))


def dataset_from_simulation(config, scene_spec, spec: FeatureSpec = FeatureSpec(), group: int = 0,
                            start_ns: int = 0, progress=None, params=None) -> Dataset:
    """Simulate a session and pair every frame's cloud with its exact ground truth.

    The cloud is what /radar/points carries: the nodes' pipeline (core.dsp.pipeline.RawChain with ``params``,
    default the nodes' defaults, for the scene's mounting: range-Doppler, CA-CFAR, MVDR, region of
    interest, 9-frame window) applied to the simulated raw frames. Features and joints are stored in the
    canonical frame of the mounting (core.radar.mounting), as the model sees and predicts them. The first
    frames, whose window is not full yet, are skipped. ``progress(done, total)`` is called now and then.
    With several subjects every frame gives one sample per person: their share of the cloud
    (core.pose.people.person_shares about the true pelvises, as pose_inference runs the model on each
    tracked person's points) with their skeleton, where the share has at least the points a person candidate
    needs (core.pose.people.SegmentParams.min_points); the samples of one frame follow each other, person by
    person, with the frame's stamp.
    """
    from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
    from radarpose_ros.core.pose.metrics import pelvis_xy
    from radarpose_ros.core.pose.people import SegmentParams, person_shares
    from radarpose_ros.core.radar.adc import raw_to_cube
    from radarpose_ros.core.sim.scene import SimulatedScene

    if scene_spec.subjects < 1:
        raise ValueError("a training dataset needs at least one subject")
    scene = SimulatedScene(config, scene_spec)
    mounting = scene.mounting
    chain = RawChain((params or PipelineParams()).with_mounting(mounting))
    warm_up = chain.clouds.window.frames
    period_ns = int(round(config.frame_period_s * 1e9))
    features, origins, joints, stamps, labels = [], [], [], [], []
    for index in range(scene.frames):
        words, truths = scene.frame(index)
        cloud = chain.cloud(raw_to_cube(words, config), config, index)
        if progress is not None and (index + 1) % 60 == 0:
            progress(index + 1, scene.frames)
        if index + 1 < warm_up:
            continue
        if len(truths) == 1:
            parts = [cloud]
        else:
            shares = person_shares(np.stack([cloud["x"], cloud["y"]], axis=1),
                                   np.array([pelvis_xy(t.joints) for t in truths]))
            parts = [cloud[share] for share in shares]
        for part, truth in zip(parts, truths):
            if len(truths) > 1 and len(part) < SegmentParams().min_points:
                continue  # too few points to be a person for pose_inference: not a sample it would see
            feature, origin = encode(mounting.cloud_to_canonical(part), spec)
            features.append(feature)
            origins.append(origin)
            joints.append(mounting.radar_to_canonical(truth.joints))
            stamps.append(start_ns + index * period_ns)
            labels.append(truth.pose_label)
    n = len(features)
    return Dataset(np.array(features, dtype=np.float32).reshape(n, *spec.shape), np.array(joints, dtype=np.float32),
                   np.ones((n, NUM_JOINTS), dtype=bool), np.full(n, group, dtype=np.int32),
                   np.array(stamps, dtype=np.int64), np.array(labels, dtype=str), spec.channels, spec.kind,
                   np.array(origins, dtype=np.float32).reshape(n, 3))
