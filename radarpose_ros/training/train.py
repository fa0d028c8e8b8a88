"""`radarpose train`: the study's CNN on a dataset, to an ONNX model with metadata and a report.

The architecture (thesis 4.7.1): convolution blocks with batch normalisation and
max pooling on the 8 x 8 point map, dense layers of 512 and 256 units with
dropout and L2 (weight decay), 39 outputs (13 joints x 3). Adam at 5e-4, MAE
(L1) loss, early stopping on the validation loss and learning-rate reduction on
plateau. Inputs are normalised per channel with statistics of the training set,
stored in the model.

Splits never put frames of one recording group on both sides: validation (and
test) groups are held out whole, or, with a single group, the last part of the
recording in time is held out (``split_by_time``).
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from radarpose_ros.core.npz import read_npz
from radarpose_ros.core.pose.features import (
    MAX_CONTEXT_S,
    MIRROR_NEGATED,
    VIEW_DERIVED,
    VIEW_X_RANGE,
    VIEW_Y_RANGE,
    VIEW_Z_RANGE,
    empty_cells,
    mirror_signs,
    normalise,
    origin_channels,
    stack_earlier,
)
from radarpose_ros.core.pose.metrics import mae, mae_per_axis, mpjpe, pje
from radarpose_ros.core.pose.model import METADATA_KEY, ModelMetadata
from radarpose_ros.core.pose.skeleton import JOINT_NAMES, MIRRORED_JOINTS, NUM_JOINTS
from radarpose_ros.offline.dataset import Dataset
from radarpose_ros.training import DROPOUT, HEADS, LEARNING_RATE, LR_SCHEDULES, WEIGHT_DECAY
from radarpose_ros.training.compact import CompactionReport, compact_or_flush

MODEL_VERSION = 1


def pooled_relu(pool: bool) -> list[nn.Module]:
    """ReLU, or ReLU and 2 x 2 max pooling as MaxPool then ReLU: the same function (the maximum of
    rectified values is the rectified maximum) with the ReLU and its gradient on a quarter of the values,
    and the same parameter names as ReLU then MaxPool (neither has parameters)."""
    return [nn.MaxPool2d(2), nn.ReLU()] if pool else [nn.ReLU()]


def relu_then_pool(model: nn.Module) -> nn.Module:
    """``model`` (StudyCnn, ViewCnn) with each block's MaxPool, ReLU put back as ReLU, MaxPool: the layout
    as first written, the same function, for comparisons (benchmarks/bench_training.py, the tests)."""
    layers: list[nn.Module] = []
    for layer in model.features:
        if isinstance(layer, nn.ReLU) and layers and isinstance(layers[-1], nn.MaxPool2d):
            layers.insert(len(layers) - 1, layer)
        else:
            layers.append(layer)
    model.features = nn.Sequential(*layers)
    return model


class StudyCnn(nn.Module):
    """Conv(32)-BN-ReLU, Conv(64)-BN-ReLU-MaxPool, Conv(128)-BN-ReLU-MaxPool, Dense 512, Dense 256, 39 outputs."""

    def __init__(self, channels: int, side: int = 8, dropout: float = DROPOUT):
        super().__init__()

        def block(cin, cout, pool):
            return [nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout)] + pooled_relu(pool)

        self.features = nn.Sequential(*block(channels, 32, False), *block(32, 64, True), *block(64, 128, True))
        flat = 128 * (side // 4) ** 2
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(flat, 512), nn.ReLU(), nn.Dropout(dropout),
                                  nn.Linear(512, 256), nn.ReLU(), nn.Dropout(dropout), nn.Linear(256, NUM_JOINTS * 3))

    def forward(self, x):
        return self.head(self.features(x)).view(-1, NUM_JOINTS, 3)


class ViewCnn(nn.Module):
    """For the front and side views [C, bins, 2 bins] (core.pose.features): three blocks Conv-BN-ReLU-MaxPool
    (24, 48, 96 filters: fewer than StudyCnn's, its input is larger and inference must stay within
    1 ms on one core), then dense 512 and 256 with dropout, 39 outputs, as the study's head. Side by side
    with 16, 32, 64 filters and one dense layer of 256, same data and augmentation: validation MPJPE 8.8
    against 10.8 cm after three epochs (docs/models.md)."""

    def __init__(self, channels: int, rows: int, columns: int, dropout: float = DROPOUT):
        super().__init__()

        def block(cin, cout):
            return [nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout)] + pooled_relu(True)

        self.features = nn.Sequential(*block(channels, 24), *block(24, 48), *block(48, 96))
        flat = 96 * (rows // 8) * (columns // 8)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(flat, 512), nn.ReLU(), nn.Dropout(dropout),
                                  nn.Linear(512, 256), nn.ReLU(), nn.Dropout(dropout), nn.Linear(256, NUM_JOINTS * 3))

    def forward(self, x):
        return self.head(self.features(x)).view(-1, NUM_JOINTS, 3)


class IntegralViewCnn(nn.Module):
    """For the views, a joint's position as the expectation over a map of where it is (integral regression,
    "soft-argmax") instead of 39 numbers from dense layers: the front view's map gives its lateral position
    and height, the side view's its depth and height (the mean of the two heights), plus a small correction
    from the whole map's mean features (the joints a view cannot place, such as ankles below the lowest
    cell's centre). The maps keep the views' geometry, so a joint that moves in the views moves in the
    output the same way, which dense layers have to learn for every position.

    Convolutions: 24 and 48 filters, each pooled (the views at a quarter of their resolution), then 96 and
    64 (the last dilated by 2: each cell sees the whole person), then one 1 x 1 convolution to a map per
    joint and view; the front view's maps are read from its half of the cells, the side view's from the
    other; the cells' centres come from the views' extents (core.pose.features)."""

    def __init__(self, channels: int, rows: int, columns: int):
        super().__init__()

        def block(cin, cout, pool, dilation=1):
            return [nn.Conv2d(cin, cout, 3, padding=dilation, dilation=dilation), nn.BatchNorm2d(cout)] + \
                pooled_relu(pool)

        self.features = nn.Sequential(*block(channels, 24, True), *block(24, 48, True), *block(48, 96, False),
                                      *block(96, 64, False, dilation=2))
        self.maps = nn.Conv2d(64, 2 * NUM_JOINTS, 1)
        self.correction = nn.Linear(64, NUM_JOINTS * 3)
        nn.init.zeros_(self.correction.weight)
        nn.init.zeros_(self.correction.bias)
        self.half = columns // 8  # map columns per view

        def centres(extent, n):  # of the map's cells, in metres
            lo, hi = extent
            return torch.linspace(lo + (hi - lo) / (2 * n), hi - (hi - lo) / (2 * n), n)

        self.register_buffer("z_cells", centres(VIEW_Z_RANGE, rows // 4))
        self.register_buffer("y_cells", centres(VIEW_Y_RANGE, self.half))
        self.register_buffer("x_cells", centres(VIEW_X_RANGE, self.half))

    def forward(self, x):
        features = self.features(x)
        correction = self.correction(features.mean(dim=(2, 3))).view(-1, NUM_JOINTS, 3)
        return self.joints_from_maps(self.maps(features)) + correction

    def joints_from_maps(self, maps):
        """[B, 13, 3] joints (x, y, z; m) of maps [B, 2 x 13, rows / 4, columns / 4] of logits: the first 13
        maps' front-view half and the last 13's side-view half, each a softmax over its cells."""
        b, _, rows, _ = maps.shape
        front = maps[:, :NUM_JOINTS, :, :self.half].reshape(b, NUM_JOINTS, -1).softmax(dim=-1)
        side = maps[:, NUM_JOINTS:, :, self.half:].reshape(b, NUM_JOINTS, -1).softmax(dim=-1)
        front = front.reshape(b, NUM_JOINTS, rows, self.half)
        side = side.reshape(b, NUM_JOINTS, rows, self.half)
        y = front.sum(dim=2) @ self.y_cells
        x_ = side.sum(dim=2) @ self.x_cells
        z = 0.5 * (front.sum(dim=3) + side.sum(dim=3)) @ self.z_cells
        return torch.stack([x_, y, z], dim=-1)


def build_model(dataset: Dataset, dropout: float, extra_channels: int = 0, context: bool = False,
                head: str = "dense") -> nn.Module:
    """The network for the dataset's features (and ``extra_channels`` derived ones, and as many again for an
    earlier window with ``context``): StudyCnn for point maps, ViewCnn for views (IntegralViewCnn with
    ``head`` "integral")."""
    channels, rows, columns = dataset.features.shape[1:]
    channels = (channels + extra_channels) * (2 if context else 1)
    if head not in HEADS:
        raise ValueError(f"unknown network head '{head}'; one of {HEADS}")
    if head == "integral":
        if dataset.kind != "views" or rows % 4 or columns % 8:
            raise ValueError(f"the integral head needs views features with rows a multiple of 4 and columns of 8, "
                             f"got '{dataset.kind}' [{rows}, {columns}]")
        return IntegralViewCnn(channels, rows, columns)
    if dataset.kind == "views":
        return ViewCnn(channels, rows, columns, dropout)
    return StudyCnn(channels, rows, dropout)


@dataclasses.dataclass
class TrainParams:
    epochs: int = 150
    batch_size: int = 64
    learning_rate: float = LEARNING_RATE
    weight_decay: float = WEIGHT_DECAY  # L2, through Adam's weight_decay
    dropout: float = DROPOUT
    patience: int = 20  # early stopping
    lr_patience: int = 8  # learning-rate reduction on plateau (factor 0.5)
    seed: int = 0
    progress: bool = True
    augment_shift_m: float = 0.0  # random translation of each training sample (cloud and joints), up to this
    augment_mirror: bool = False  # views: mirror half the samples left-right (front view and joints, y -> -y)
    time_limit_s: float = 0.0  # stop after the epoch that passes this (0: no limit); the best epoch is kept
    centre: str = ""  # "xy" / "xyz": those coordinates and the joints relative to each map's mean point
    lr_schedule: str = "plateau"  # "plateau" (the study's) or "cosine": annealed over the run (below)
    lr_final_fraction: float = 0.02  # cosine: the learning rate at the end, as a fraction of the initial one
    # views: channels computed from each sample's origin (core.pose.features.VIEW_DERIVED, e.g. "range"), after
    # the dataset's own; built per batch, so a large dataset is not copied with one more channel.
    extra_channels: tuple[str, ...] = ()
    # views: also the views of the window that ended this long before each sample's (core.pose.features,
    # "temporal context"; 0: none), from the same recording, shifted to the sample's centre.
    context_s: float = 0.0
    head: str = "dense"  # views: "dense" (ViewCnn) or "integral" (IntegralViewCnn)
    init: str = ""  # a checkpoint that ``train`` wrote (<model>_checkpoint.npz): start from its weights and normalisation


CHECKPOINT_FORMAT = "radarpose-checkpoint-1"


def checkpoint_path(out: str | Path) -> Path:
    """Where ``train`` writes the checkpoint of the model ``out`` (.onnx): its weights before compaction, as
    plain arrays in an .npz (nothing in it is unpickled)."""
    out = Path(out)
    return out.with_name(out.stem + "_checkpoint.npz")


def _checkpoint_input(dataset: Dataset, params: TrainParams) -> dict:
    """What a checkpoint's network takes: it must match to start from it."""
    return {"kind": dataset.kind, "channels": list(dataset.channels) + list(params.extra_channels),
            "shape": list(dataset.features.shape[2:]), "head": params.head, "context_s": float(params.context_s)}


WEIGHT_PREFIX = "weight:"  # the archive's name of every state_dict entry


def write_checkpoint(path: Path, model: nn.Module, mean: np.ndarray, std: np.ndarray, dataset: Dataset,
                     params: TrainParams) -> None:
    meta = {"format": CHECKPOINT_FORMAT, "input": _checkpoint_input(dataset, params), "dropout": params.dropout}
    weights = {WEIGHT_PREFIX + k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    np.savez(path, meta=np.array(json.dumps(meta)), mean=np.asarray(mean, np.float64), std=np.asarray(std, np.float64),
             **weights)


def read_checkpoint(path: str | Path) -> dict:
    """The checkpoint ``path`` that ``train`` wrote ({"input", "mean", "std", "state_dict", ...}); ValueError
    naming the file and the cause otherwise."""
    try:
        arrays = read_npz(path, ("meta", "mean", "std"), "checkpoint of radarpose train")
        meta = json.loads(str(arrays["meta"]))
    except ValueError as error:  # NpzError is one; and a meta that is not JSON
        raise ValueError(f"--init {error}") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"--init {path}: not a checkpoint of radarpose train (format {CHECKPOINT_FORMAT})")
    state = {k[len(WEIGHT_PREFIX):]: torch.from_numpy(v) for k, v in arrays.items() if k.startswith(WEIGHT_PREFIX)}
    return {**meta, "mean": arrays["mean"], "std": arrays["std"], "state_dict": state}


def load_checkpoint(path: str | Path, dataset: Dataset, params: TrainParams) -> dict:
    """The checkpoint ``path`` for training on ``dataset`` with ``params``; ValueError naming the file and the
    cause when it cannot be read or its network takes another input."""
    state = read_checkpoint(path)
    wanted = _checkpoint_input(dataset, params)
    different = {k: (state["input"].get(k), v) for k, v in wanted.items() if state["input"].get(k) != v}
    if different:
        raise ValueError(f"--init {path}: its network takes another input than this training's: "
                         + "; ".join(f"{k} {a} against {b}" for k, (a, b) in different.items()))
    return state


def stretches(stamps_ns: np.ndarray, gap_s: float) -> list[np.ndarray]:
    """Indices into ``stamps_ns`` (in time order) of its continuous stretches: a new one starts wherever
    the stamps jump by more than ``gap_s`` (0: one stretch)."""
    order = np.argsort(stamps_ns, kind="stable")
    if gap_s <= 0 or len(order) < 2:
        return [order]
    jumps = np.flatnonzero(np.diff(stamps_ns[order]) > gap_s * 1e9) + 1
    return np.split(order, jumps)


def split(dataset: Dataset, validation_fraction: float = 0.2, test_groups: tuple[int, ...] = (),
          test_fraction: float = 0.0, stretch_gap_s: float = 0.0, guard: int = 0
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(train, validation, test) indices, frames of one time span never on two sides.

    Test: the given groups, whole, and the last ``test_fraction`` in time of every other group.
    Validation: the last ``validation_fraction`` of what remains of each. With ``stretch_gap_s`` a group
    is cut into its continuous stretches (``stretches``; e.g. MARS's separate movements) and the
    fractions are taken from the end of every stretch, so that training sees every stretch. ``guard``
    samples are dropped at the start of each held-out part: with windows of W frames, W - 1 keeps a
    held-out sample's frames out of every training window.
    """
    if not 0.0 <= test_fraction < 1.0 or not 0.0 < validation_fraction < 1.0:
        raise ValueError(f"the held-out fractions must be in [0, 1), got test {test_fraction}, "
                         f"validation {validation_fraction}")
    index = np.arange(len(dataset))
    test = [index[np.isin(dataset.groups, test_groups)]]
    rest = index[~np.isin(dataset.groups, test_groups)]
    empty = np.zeros(0, dtype=index.dtype)
    train, validation = [empty], [empty]  # (every group may be a test group)
    for group in np.unique(dataset.groups[rest]):
        members = rest[dataset.groups[rest] == group]
        for stretch in stretches(dataset.stamps_ns[members], stretch_gap_s):
            ordered = members[stretch]
            test_cut = int(round(len(ordered) * (1 - test_fraction)))
            validation_cut = int(round(test_cut * (1 - validation_fraction)))
            train.append(ordered[:validation_cut])
            validation.append(ordered[validation_cut + guard:test_cut])
            test.append(ordered[test_cut + guard:])  # empty without a test fraction
    return np.concatenate(train), np.concatenate(validation), np.concatenate(test)


def folds(dataset: Dataset, k: int) -> list[np.ndarray]:
    """k held-out index sets: whole groups when there are at least k, else k consecutive time blocks per group."""
    groups = np.unique(dataset.groups)
    if len(groups) >= k:
        return [np.flatnonzero(np.isin(dataset.groups, part)) for part in np.array_split(groups, k)]
    blocks: list[list[np.ndarray]] = [[] for _ in range(k)]
    for group in groups:
        members = np.flatnonzero(dataset.groups == group)
        members = members[np.argsort(dataset.stamps_ns[members], kind="stable")]
        for i, part in enumerate(np.array_split(members, k)):
            blocks[i].append(part)
    return [np.concatenate(parts) for parts in blocks]


def cross_validate(dataset: Dataset, k: int, params: TrainParams) -> dict:
    """k-fold cross-validation: train on k-1 folds (last 20 % in time of them for early stopping), test on one."""
    results = []
    for i, held_out in enumerate(folds(dataset, k)):
        rest = np.setdiff1d(np.arange(len(dataset)), held_out)
        sub = dataset.subset(rest)
        train_idx, val_idx, _ = split(sub)
        model, mean, std, _ = train_model(sub, train_idx, val_idx, dataclasses.replace(params, progress=False))
        inputs_of = InputAssembler(dataset, mean, std, params.extra_channels, params.context_s)
        results.append(evaluation(predict(model, inputs_of, held_out), dataset, held_out))
        if params.progress:
            sys.stderr.write(f"fold {i + 1}/{k}: MPJPE {results[-1]['mpjpe_m'] * 100:.1f} cm\n")
    mpjpes = np.array([r["mpjpe_m"] for r in results])
    return {"folds": results, "mpjpe_m_mean": float(mpjpes.mean()), "mpjpe_m_std": float(mpjpes.std())}


def _progress(epoch: int, epochs: int, train_loss: float, val_loss: float, enabled: bool) -> None:
    if not enabled:
        return
    done = int(30 * (epoch + 1) / epochs)
    sys.stderr.write(f"\r[{'#' * done}{'.' * (30 - done)}] epoch {epoch + 1}/{epochs} "
                     f"train MAE {train_loss * 100:.2f} cm, validation MAE {val_loss * 100:.2f} cm")
    sys.stderr.flush()


def train_model(dataset: Dataset, train_idx: np.ndarray, val_idx: np.ndarray, params: TrainParams):
    """Train; returns (model in eval mode, normalisation mean, std, history dict)."""
    torch.manual_seed(params.seed)
    np.random.seed(params.seed)
    torch.set_num_threads(max(1, torch.get_num_threads()))
    # Denormal floats (tiny gradients and weights late in training) make CPU arithmetic many times
    # slower; a 124-subject run slowed from 1-2 minutes per epoch to over 10 without this. They are
    # flushed to zero.
    torch.set_flush_denormal(True)
    started = time.monotonic()
    mean, std = channel_statistics(dataset.features, train_idx)
    negated = [c for c, name in enumerate(dataset.channels) if name in MIRROR_NEGATED]
    # About zero, so that the mirror image only changes their sign in the normalised maps too.
    std[negated], mean[negated] = np.sqrt(np.square(std[negated]) + np.square(mean[negated])), 0.0
    # (temporal context, whose input holds the channels twice, refuses these channels: ``train``)
    signs = (torch.from_numpy(mirror_signs(tuple(dataset.channels) + tuple(params.extra_channels), dataset.spec.bins))
             if negated else None)
    extra = origin_channels(dataset.origins[train_idx], params.extra_channels)  # one value per sample and channel
    mean = np.concatenate([mean, extra.mean(axis=0, dtype=np.float64)])
    std = np.concatenate([std, extra.std(axis=0, dtype=np.float64) + 1e-6])
    start = load_checkpoint(params.init, dataset, params) if params.init else None
    if start is not None:  # its normalisation: the weights were learnt on inputs scaled that way
        mean, std = np.array(start["mean"], dtype=np.float64), np.array(start["std"], dtype=np.float64)

    inputs_of = InputAssembler(dataset, mean, std, params.extra_channels, params.context_s)
    yt, vt = torch.from_numpy(dataset.joints), torch.from_numpy(dataset.valid)
    xyz = [dataset.channels.index(c) for c in ("x", "y", "z")] if params.augment_shift_m > 0 else []
    model = build_model(dataset, params.dropout, len(params.extra_channels), params.context_s > 0, params.head)
    if start is not None:
        try:
            model.load_state_dict(start["state_dict"])
        except RuntimeError as error:
            raise ValueError(f"--init {params.init}: its weights do not fit the network "
                             f"({str(error).splitlines()[0]})") from None
    model = model.to(memory_format=torch.channels_last)
    optimiser = torch.optim.Adam(model.parameters(), lr=params.learning_rate, weight_decay=params.weight_decay)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimiser, factor=0.5, patience=params.lr_patience)

    def l1(pred, truth, valid):
        return ((pred - truth).abs() * valid[..., None]).sum() / (valid.sum() * 3).clamp(min=1)

    history = {"train_mae_m": [], "validation_mae_m": [], "learning_rate": []}
    best_state, best_loss, since_best = None, float("inf"), 0
    generator = torch.Generator().manual_seed(params.seed)
    for epoch in range(params.epochs):
        model.train()
        order = train_idx[torch.randperm(len(train_idx), generator=generator).numpy()]
        total, count = 0.0, 0
        for start in range(0, len(order), params.batch_size):
            batch = order[start:start + params.batch_size]
            if len(batch) < 2:
                continue  # batch norm needs two samples
            if params.lr_schedule == "cosine":
                progress = (epoch + start / len(order)) / params.epochs
                if params.time_limit_s:
                    progress = max(progress, (time.monotonic() - started) / params.time_limit_s)
                for group in optimiser.param_groups:
                    group["lr"] = cosine_rate(params.learning_rate, params.lr_final_fraction, progress)
            optimiser.zero_grad()
            inputs, targets = torch.from_numpy(inputs_of(batch)), yt[batch]
            if params.augment_shift_m > 0:
                inputs, targets = _shift(inputs, targets, params.augment_shift_m, xyz, mean, std, generator)
            if params.augment_mirror:
                inputs, targets = mirror_views(inputs, targets, torch.rand(len(batch), generator=generator) < 0.5,
                                               signs)
            loss = l1(model(channels_last(inputs)), targets, vt[batch])
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
            count += len(batch)
        model.eval()
        with torch.no_grad():
            val_loss = validation_mae(model, inputs_of, val_idx, yt, vt) if len(val_idx) else total / max(count, 1)
        if params.lr_schedule == "plateau":
            scheduler.step(val_loss)
        history["train_mae_m"].append(total / max(count, 1))
        history["validation_mae_m"].append(val_loss)
        history["learning_rate"].append(optimiser.param_groups[0]["lr"])
        _progress(epoch, params.epochs, total / max(count, 1), val_loss, params.progress)
        if val_loss < best_loss - 1e-5:
            best_loss, since_best = val_loss, 0
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        else:
            since_best += 1
            if since_best >= params.patience:
                break
        if params.time_limit_s and time.monotonic() - started > params.time_limit_s:
            if params.progress:
                sys.stderr.write(f"\ntime limit of {params.time_limit_s:.0f} s reached after epoch {epoch + 1}")
            break
    if params.progress:
        sys.stderr.write("\n")
    model.load_state_dict(best_state)
    model.eval()
    return model.to(memory_format=torch.contiguous_format), mean.astype(np.float32), std.astype(np.float32), history


class InputAssembler:
    """The network's normalised inputs [n, C, H, W] of any samples of a dataset, assembled per call: the
    samples' stored features normalised (a copy of those samples only: a copy of every sample would double
    the memory a large dataset needs), the derived channels and, with ``context_s``, the earlier window's
    channels (core.pose.features.stack_context, as inference stacks them)."""

    def __init__(self, dataset: Dataset, mean: np.ndarray, std: np.ndarray, extra_channels: tuple[str, ...],
                 context_s: float = 0.0):
        self.extra_channels = extra_channels
        self.features = dataset.features
        stored = dataset.features.shape[1]
        self.stored_mean, self.stored_std = mean[:stored], std[:stored]
        self.origins = dataset.origins
        self.mean, self.std = mean[stored:], std[stored:]
        self.empty = empty_cells(mean, std)
        self.earlier = dataset.earlier_windows(context_s)

    def _own(self, idx: np.ndarray) -> np.ndarray:
        x = self.features[idx]
        if x.dtype == np.float16:  # held as half (train --features-float16): torch widens it 6 times as fast as NumPy
            x = torch.from_numpy(x).float().numpy()
        x = normalise(x, self.stored_mean, self.stored_std)  # a new array: the dataset stays raw
        if not self.extra_channels:
            return x
        constants = ((origin_channels(self.origins[idx], self.extra_channels) - self.mean) / self.std)
        n, _, rows, columns = x.shape
        planes = np.broadcast_to(constants.astype(np.float32)[:, :, None, None], (n, len(self.extra_channels), rows,
                                                                                   columns))
        return np.concatenate([x, planes], axis=1)

    def __call__(self, idx: np.ndarray) -> np.ndarray:
        return stack_earlier(self._own, np.asarray(idx), self.earlier, self.origins, self.empty)


def channels_last(inputs: torch.Tensor) -> torch.Tensor:
    """A batch [n, C, H, W] stored channels last, as training keeps the network: the CPU's convolutions
    are faster that way (benchmarks/bench_training.py; docs/models.md, "Training"). The values are the same."""
    return inputs.contiguous(memory_format=torch.channels_last)


def validation_mae(model, inputs_of: InputAssembler, idx: np.ndarray, yt, vt, batch: int = 2048) -> float:
    """The L1 loss over the validation samples ``idx``, in batches (the whole set at once needs gigabytes of
    activations)."""
    error, weight = 0.0, 0.0
    for start in range(0, len(idx), batch):
        part = idx[start:start + batch]
        pred = model(channels_last(torch.from_numpy(inputs_of(part))))
        error += float(((pred - yt[part]).abs() * vt[part][..., None]).sum())
        weight += float(vt[part].sum()) * 3
    return error / max(weight, 1.0)


def _shift(inputs, targets, limit_m: float, xyz: list[int], mean, std, generator):
    """Translate every sample's points (not the zero padding) and joints by one random offset."""
    n = len(inputs)
    offset = (torch.rand(n, 3, generator=generator) * 2 - 1) * limit_m
    raw = inputs.clone()
    padding = torch.ones(inputs.shape[0], inputs.shape[2], inputs.shape[3], dtype=torch.bool)
    for c in range(inputs.shape[1]):
        padding &= (inputs[:, c] * float(std[c]) + float(mean[c])).abs() < 1e-6
    for axis, c in enumerate(xyz):
        shifted = raw[:, c] + (offset[:, axis] / float(std[c]))[:, None, None]
        raw[:, c] = torch.where(padding, raw[:, c], shifted)
    return raw, targets + offset[:, None, :]


def channel_statistics(x: np.ndarray, idx: np.ndarray, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation (+1e-6) per channel of the samples ``x[idx]`` [N, C, H, W], in float64,
    accumulated over chunks of samples so that no copy of the whole selection is made."""
    channels = x.shape[1]
    total, squares, count = np.zeros(channels), np.zeros(channels), 0
    for start in range(0, len(idx), chunk):
        part = np.asarray(x[idx[start:start + chunk]], dtype=np.float64)
        total += part.sum(axis=(0, 2, 3))
        squares += np.square(part).sum(axis=(0, 2, 3))
        count += part.shape[0] * part.shape[2] * part.shape[3]
    mean = total / max(count, 1)
    std = np.sqrt(np.maximum(squares / max(count, 1) - mean ** 2, 0.0)) + 1e-6
    return mean, std


def cosine_rate(initial: float, final_fraction: float, progress: float) -> float:
    """Cosine annealing from ``initial`` (progress 0) to ``initial * final_fraction`` (progress 1 and
    after). Progress is the larger of the epochs done and the time used, as fractions of their limits:
    a run stopped by its time limit still ends annealed, however many epochs fitted."""
    progress = min(max(progress, 0.0), 1.0)
    return initial * (final_fraction + (1.0 - final_fraction) * 0.5 * (1.0 + math.cos(math.pi * progress)))


def mirror_views(inputs, targets, which, signs=None):
    """Views samples ``which`` (bool [batch]) mirrored left-right: the front view's columns reversed (its
    lateral extent is symmetric about the origin), then multiplied by ``signs`` [C, 1, W] when given
    (``mirror_signs``: the side view's MIRROR_NEGATED channels, normalised about zero, change sign), and the
    joints' y negated with left and right swapped. A mirrored person is as plausible as the person."""
    if not bool(which.any()):
        return inputs, targets
    inputs, targets = inputs.clone(), targets.clone()
    front = inputs.shape[3] // 2
    inputs[which, :, :, :front] = torch.flip(inputs[which, :, :, :front], dims=[3])
    if signs is not None:
        inputs[which] = inputs[which] * signs
    mirrored = targets[which][:, list(MIRRORED_JOINTS)]
    mirrored[..., 1] = -mirrored[..., 1]
    targets[which] = mirrored
    return inputs, targets


def predict(model, inputs_of: InputAssembler, idx: np.ndarray, batch: int = 4096) -> np.ndarray:
    out = []
    for start in range(0, len(idx), batch):
        with torch.no_grad():
            out.append(model(channels_last(torch.from_numpy(inputs_of(idx[start:start + batch])))).numpy())
    return np.concatenate(out) if out else np.zeros((0, NUM_JOINTS, 3), np.float32)


def evaluation(predicted: np.ndarray, dataset: Dataset, idx: np.ndarray) -> dict:
    truth, valid = dataset.joints[idx], dataset.valid[idx]
    return {"frames": int(len(idx)), "mpjpe_m": mpjpe(predicted, truth, valid), "mae_m": mae(predicted, truth, valid),
            "mae_axis_m": mae_per_axis(predicted, truth, valid).tolist(),
            "pje_m": np.nan_to_num(pje(predicted, truth, valid), nan=-1.0).tolist()}


def export_onnx(model, path: Path, metadata: ModelMetadata, shape: tuple[int, int, int]) -> CompactionReport:
    """Write ``model`` as ONNX with ``metadata``, the units training left dead removed and tiny weights
    flushed (training.compact: the same outputs, a fraction of the time; the integral head's graph is not a
    chain of layers, and only has its tiny weights flushed)."""
    import onnx

    dummy = torch.zeros(1, *shape)
    torch.onnx.export(model, dummy, str(path), input_names=["features"], output_names=["joints"],
                      dynamic_axes={"features": {0: "batch"}, "joints": {0: "batch"}}, dynamo=False)
    proto = onnx.load(str(path))
    entry = proto.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, metadata.to_json()
    proto.doc_string = "radarpose_ros skeleton CNN (13 joints in radar_link)"
    proto, compaction = compact_or_flush(proto)
    onnx.save(proto, str(path))
    return compaction


def write_plots(report: dict, history: dict, out_prefix: Path) -> list[str]:
    """Loss curves and PJE per joint as PNG; returns the file names."""
    from radarpose_ros.offline.plots import plot_losses, plot_pje

    held_out = report.get("test") or report["validation"]
    which = "test" if report.get("test") else "validation"
    files = [plot_losses(history, out_prefix.with_name(out_prefix.name + "_loss.png")),
             plot_pje(held_out["pje_m"], f"per-joint error ({which})",
                      out_prefix.with_name(out_prefix.name + "_pje.png"))]
    return [f.name for f in files]


def centred_dataset(dataset: Dataset, axes: str = "xyz") -> Dataset:
    """The dataset with every map's coordinates on ``axes`` and its joints taken relative to the map's mean."""
    from radarpose_ros.core.pose.features import centre_offsets, centred

    if set(axes) - set("xyz") or not axes:
        raise ValueError(f"centre axes must be 'xy' or 'xyz' (any of x, y, z), got '{axes}'")
    offsets = centre_offsets(dataset.features, dataset.channels, axes)
    return dataclasses.replace(dataset, features=centred(dataset.features, dataset.channels, offsets),
                               joints=(dataset.joints - offsets[:, None, :]).astype(np.float32))


def train(dataset: Dataset, out: str | Path, params: TrainParams = TrainParams(), test_groups: tuple[int, ...] = (),
          description: str = "", window: int = 1, k_folds: int = 0, test_fraction: float = 0.0,
          stretch_gap_s: float = 0.0) -> dict:
    """Train, evaluate on the held-out parts, export ``out`` (.onnx) with ``out``_report.json and plots.
    The held-out parts are ``split``'s, with a guard of ``window - 1`` samples."""
    out = Path(out)
    started = time.time()
    if params.centre and dataset.kind != "points":
        raise ValueError(f"--centre applies to point maps; '{dataset.kind}' features are centred already")
    if params.lr_schedule not in LR_SCHEDULES:
        raise ValueError(f"unknown learning-rate schedule '{params.lr_schedule}'; one of {LR_SCHEDULES}")
    if not (math.isfinite(params.learning_rate) and params.learning_rate > 0.0):
        raise ValueError(f"the learning rate must be a finite number above 0, got {params.learning_rate}")
    if not 0.0 < params.lr_final_fraction <= 1.0:
        raise ValueError(f"the final learning-rate fraction must be in (0, 1], got {params.lr_final_fraction}")
    if not 0.0 <= params.dropout < 1.0:
        raise ValueError(f"the dropout rate must be in [0, 1), got {params.dropout}")
    if not (math.isfinite(params.weight_decay) and params.weight_decay >= 0.0):
        raise ValueError(f"the weight decay must be a finite number, 0 or more, got {params.weight_decay}")
    if params.augment_mirror and dataset.kind != "views":
        raise ValueError("mirror augmentation applies to views features (--features views)")
    if params.augment_shift_m > 0 and dataset.kind != "points":
        raise ValueError(f"shift augmentation applies to point maps, not to '{dataset.kind}' features")
    if params.context_s and (dataset.kind != "views" or not 0.0 < params.context_s <= MAX_CONTEXT_S):
        raise ValueError(f"temporal context applies to views features, 0 to {MAX_CONTEXT_S:g} s back; got "
                         f"{params.context_s} s "
                         f"for '{dataset.kind}' features")
    if params.context_s and any(name in MIRROR_NEGATED for name in dataset.channels):
        raise ValueError(f"temporal context cannot move the '{', '.join(MIRROR_NEGATED)}' channel's offsets to "
                         "the current centre: leave it out of --channels, or the context")
    if params.extra_channels and dataset.kind != "views":
        raise ValueError(f"channels derived from the origin ({VIEW_DERIVED}) apply to views features")
    unknown = [c for c in params.extra_channels if c not in VIEW_DERIVED or c in dataset.channels]
    if unknown:
        raise ValueError(f"cannot add channels {unknown}: the derived ones are {VIEW_DERIVED}, "
                         f"the dataset has {dataset.channels}")
    # Targets are the joints relative to each sample's origin (zero for point maps); distances, and
    # so every metric below, are the same either way.
    dataset = dataclasses.replace(dataset, joints=(dataset.joints - dataset.origins[:, None, :]).astype(np.float32))
    if params.centre:
        # Distances are the same relative to the centre: the metrics below need no offset added back.
        dataset = centred_dataset(dataset, params.centre)
    train_idx, val_idx, test_idx = split(dataset, test_groups=test_groups, test_fraction=test_fraction,
                                         stretch_gap_s=stretch_gap_s, guard=max(window - 1, 0))
    if len(train_idx) < 4 or len(val_idx) < 1:
        raise ValueError(f"too little data to train: {len(train_idx)} training and {len(val_idx)} validation frames")
    model, mean, std, history = train_model(dataset, train_idx, val_idx, params)
    inputs_of = InputAssembler(dataset, mean, std, params.extra_channels, params.context_s)
    report = {"model_version": MODEL_VERSION, "description": description, "window": window,
              "train_frames": int(len(train_idx)),
              "validation": evaluation(predict(model, inputs_of, val_idx), dataset, val_idx),
              "test": evaluation(predict(model, inputs_of, test_idx), dataset, test_idx) if len(test_idx)
              else None,
              "validation_by_group": {}, "test_by_group": {},
              "epochs_run": len(history["train_mae_m"]), "params": dataclasses.asdict(params),
              "features_dtype": str(dataset.features.dtype),
              "seconds": time.time() - started, "history": history}
    for part, indices in (("validation", val_idx), ("test", test_idx)):
        predicted = predict(model, inputs_of, indices)
        for group in np.unique(dataset.groups[indices]):
            members = dataset.groups[indices] == group
            report[f"{part}_by_group"][str(int(group))] = evaluation(predicted[members], dataset, indices[members])
    spec = dataset.spec
    channels = list(dataset.channels) + list(params.extra_channels)
    metadata = ModelMetadata(channels=channels, points=spec.points, side=spec.side, mean=mean.tolist(),
                             std=std.tolist(), joint_names=list(JOINT_NAMES), frame_id="radar_link", window=window,
                             centre_axes=params.centre, kind=spec.kind, context_s=params.context_s,
                             bins=spec.bins if spec.kind == "views" else 0,
                             data_summary={"frames": int(len(dataset)), "groups": int(len(np.unique(dataset.groups))),
                                           "description": description},
                             metrics={k: report[k] and {m: report[k][m] for m in ("mpjpe_m", "mae_m", "frames")}
                                      for k in ("validation", "test")})
    input_channels = (spec.shape[0] + len(params.extra_channels)) * (2 if params.context_s > 0 else 1)
    compaction = export_onnx(model, out, metadata, (input_channels,) + spec.shape[1:])
    report["compaction"] = dataclasses.asdict(compaction)
    write_checkpoint(checkpoint_path(out), model, mean, std, dataset, params)
    report["checkpoint"] = str(checkpoint_path(out))
    report["plots"] = write_plots(report, history, out.with_suffix(""))
    if k_folds > 1:
        report["cross_validation"] = cross_validate(dataset, k_folds, params)
    out.with_name(out.stem + "_report.json").write_text(json.dumps(report, indent=2))
    return report
