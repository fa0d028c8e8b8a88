"""A point-cloud window -> the CNN's input map (thesis 4.5.7-4.5.8). No ROS import.

Two representations (``FeatureSpec.kind``):

``points``, the study's mapping: the ``points`` (64) strongest points by intensity, sorted by x,
then y, then z (ascending; lexicographic), laid out row-major in an 8 x 8 map whose
channels are x, y, z, intensity and optionally velocity. A cloud with fewer points
is zero-padded at the end (after sorting). Normalisation (learnt in training,
stored in the model's metadata) is applied afterwards by ``normalise``.

Centred models (metadata ``centre_axes``, "xy" or "xyz") see those coordinates
relative to the mean of the map's points (``centre_offsets``, ``centred``) and
predict joints relative to it; the offset is added back to their output. The
mapping is then the same wherever the person stands in the room.

``views``: two projections of the whole cloud, side by side in one image of
``bins`` rows (height z) and ``2 bins`` columns: the front view (columns: y,
left-right) and the side view (columns: x, depth), with channels ``count``
(log(1 + points per cell)), ``intensity`` (the strongest point's dB, scaled)
and ``velocity`` (mean radial velocity per cell). x and y are taken relative to
the mean of the 256 strongest points (``views_centre``; z stays absolute, the
floor does not move), and the model predicts joints relative to that centre.
Every point counts, not only the strongest: the study's selection keeps the
torso, whose RCS is largest, and loses the arms (docs/models.md). An optional
channel ``range`` holds, in every cell, the centre's horizontal distance from
the radar (m): the views are relative in depth, so without it a network cannot
tell how far the person is, and a cloud's vertical spread grows with range (the
elevation beam is wide). Two optional channels tell where a moving person is now
within the window's smear (the cloud's ``frame_age`` field, core.dsp.pointcloud):
``recent``, log(1 + points per cell of the newest ``RECENT_FRAMES`` frames), and
``age``, the mean frame age of the cell's points (frames). A cloud without the
field (MARS's, bags recorded before it) counts as all new: ``recent`` equals
``count`` and ``age`` is zero. The optional channel ``hidden`` holds the coordinate that each
view projects out: in a front-view cell the mean depth (x) of its points, in a side-view cell their mean
lateral offset (y), both about the centre and limited to the other view's extent. It pairs the two views: of two limbs in one row, it says which
is in front (a walker's striding leg, an arm reaching forward), which the two projections alone cannot.
In the mirror image its side-view cells change sign (``MIRROR_NEGATED``, ``mirror_signs``); training
normalises it about zero so that this holds for the normalised maps too.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.dsp.pointcloud import FRAME_AGE

CHANNELS = ("x", "y", "z", "intensity", "velocity")
VIEW_CHANNELS = ("count", "intensity", "velocity")  # the default
VIEW_AGE_CHANNELS = ("recent", "age")  # from the points' frame_age
# Channels whose side-view cells change sign in the mirror image (y -> -y); all others keep their values.
# ``hidden``: the coordinate a view projects out, depth (front view), lateral offset (side view).
MIRROR_NEGATED = ("hidden",)
RECENT_FRAMES = 3  # the newest frames of a window that ``recent`` counts (0.1 s at 30 frames/s)
# Channels that are one constant per sample, computed from its origin [N, 3] (``origin_channels``).
_FROM_ORIGIN = {"range": lambda origins: np.hypot(origins[:, 0], origins[:, 1])}  # horizontal distance, m
VIEW_DERIVED = tuple(_FROM_ORIGIN)
KINDS = ("points", "views")

# The views' extents, m: height absolute in radar_link, lateral and depth relative to the centre.
VIEW_Z_RANGE = (-1.0, 1.3)
VIEW_Y_RANGE = (-1.0, 1.0)
VIEW_X_RANGE = (-0.8, 0.8)
VIEW_CENTRE_POINTS = 256
_INTENSITY_OFFSET_DB, _INTENSITY_SCALE_DB = 20.0, 80.0


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    points: int = 64
    side: int = 8
    channels: tuple[str, ...] = ("x", "y", "z", "intensity")
    kind: str = "points"
    bins: int = 32  # views: rows (height) of the image, and columns of each view

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown feature kind '{self.kind}'; one of {KINDS}")
        known = CHANNELS if self.kind == "points" else (VIEW_CHANNELS + VIEW_AGE_CHANNELS
                                                                + MIRROR_NEGATED + VIEW_DERIVED)
        unknown = set(self.channels) - set(known)
        if unknown or not self.channels:
            raise ValueError(f"unknown feature channels {sorted(unknown)} for '{self.kind}'; known: {known}")
        if self.kind == "points" and self.side * self.side != self.points:
            raise ValueError(f"{self.points} points do not fill a {self.side} x {self.side} map")
        if self.kind == "views" and not 8 <= self.bins <= 256:
            raise ValueError(f"views need 8 to 256 bins, got {self.bins}")

    @classmethod
    def views(cls, channels: tuple[str, ...] = VIEW_CHANNELS, bins: int = 32) -> "FeatureSpec":
        return cls(points=0, side=0, channels=tuple(channels), kind="views", bins=bins)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(channels, rows, columns): the CNN input of one sample, channels first."""
        if self.kind == "views":
            return len(self.channels), self.bins, 2 * self.bins
        return len(self.channels), self.side, self.side

    @property
    def cloud_fields(self) -> tuple[str, ...]:
        """The point fields a cloud needs for this spec."""
        if self.kind == "views":
            return ("x", "y", "z", "intensity", "velocity")
        return tuple(dict.fromkeys(("x", "y", "z", "intensity") + self.channels))

    @property
    def uses_frame_age(self) -> bool:
        """Whether the input has channels from the points' frame_age (``recent``, ``age``)."""
        return self.kind == "views" and any(name in VIEW_AGE_CHANNELS for name in self.channels)

    @property
    def full_cloud(self) -> int:
        """Points from which a cloud fills the input: the map's points, or the views' centre points."""
        return VIEW_CENTRE_POINTS if self.kind == "views" else self.points

    def to_dict(self) -> dict:
        if self.kind == "views":
            return {"kind": self.kind, "bins": self.bins, "channels": list(self.channels)}
        return {"points": self.points, "side": self.side, "channels": list(self.channels)}


def missing_frame_age(spec: FeatureSpec, fields) -> str | None:
    """Why clouds with these point ``fields`` serve ``spec`` worse than its training data did (a model with
    the frame-age channels, clouds without ``frame_age``: every point counts as new), or None."""
    if not spec.uses_frame_age or FRAME_AGE in fields:
        return None
    return (f"has no '{FRAME_AGE}' field (recorded before it, or by another driver): the model's "
            f"{', '.join(spec.channels)} input counts every point as new, so its skeletons are less accurate; "
            "use clouds from mvdr_pointcloud, or a model without the recent/age channels")


def encode(cloud: np.ndarray, spec: FeatureSpec) -> tuple[np.ndarray, np.ndarray]:
    """(input map [spec.shape] float32, origin [3] float32 it is relative to) of one cloud, either kind.
    The origin is zero for ``points`` maps (their optional centring is ``centre_offsets``)."""
    if spec.kind == "views":
        origin = views_centre(cloud)
        return view_maps(cloud, spec, origin), origin
    return feature_map(cloud, spec), np.zeros(3, dtype=np.float32)


def views_centre(cloud: np.ndarray) -> np.ndarray:
    """(x, y, 0): the mean x and y of the cloud's 256 strongest points (zero for an empty cloud)."""
    if len(cloud) == 0:
        return np.zeros(3, dtype=np.float32)
    x, y = cloud["x"], cloud["y"]
    if len(cloud) > VIEW_CENTRE_POINTS:
        strongest = np.argpartition(-cloud["intensity"], VIEW_CENTRE_POINTS - 1)[:VIEW_CENTRE_POINTS]
        x, y = x[strongest], y[strongest]  # two float gathers, not a copy of whole records
    # np.add.reduce / n is ndarray.mean's own arithmetic (the same float32 sum) without its Python wrapper
    return np.array([np.add.reduce(x) / len(x), np.add.reduce(y) / len(y), 0.0], dtype=np.float32)


def view_maps(cloud: np.ndarray, spec: FeatureSpec, origin: np.ndarray) -> np.ndarray:
    """The front and side views of a cloud, relative to ``origin`` (module docstring)."""
    b = spec.bins
    out = np.zeros((len(spec.channels), b, 2 * b), dtype=np.float32)
    if len(cloud) == 0:
        return out
    row = np.floor((cloud["z"] - VIEW_Z_RANGE[0]) * (b / (VIEW_Z_RANGE[1] - VIEW_Z_RANGE[0])))
    front = np.floor((cloud["y"] - origin[1] - VIEW_Y_RANGE[0]) * (b / (VIEW_Y_RANGE[1] - VIEW_Y_RANGE[0])))
    side = np.floor((cloud["x"] - origin[0] - VIEW_X_RANGE[0]) * (b / (VIEW_X_RANGE[1] - VIEW_X_RANGE[0])))
    # One flat index per (point, view) into the [rows, 2 b] image, the front view's entries first; ``pick``
    # says which point each entry is. Points outside a view are not in it.
    in_rows = (row >= 0) & (row < b)
    in_front = np.flatnonzero(in_rows & (front >= 0) & (front < b))
    in_side = np.flatnonzero(in_rows & (side >= 0) & (side < b))
    pick = np.concatenate([in_front, in_side])
    cell_row = row.astype(np.int64) * (2 * b)
    flat = np.concatenate([cell_row[in_front] + front[in_front].astype(np.int64),
                           cell_row[in_side] + side[in_side].astype(np.int64) + b])
    cells = b * 2 * b
    counts = np.bincount(flat, minlength=cells)

    # Only the occupied cells are computed (a person fills about a tenth of them); the others stay zero.
    occupied = np.flatnonzero(counts)
    occupied_counts = counts[occupied]

    def cell_mean(values: np.ndarray) -> np.ndarray:  # values of the (point, view) entries, in ``pick``'s order
        return np.bincount(flat, weights=values, minlength=cells)[occupied] / occupied_counts

    # Without frame ages (MARS's clouds, older bags) every point counts as new: recent = count, age = 0.
    has_age = FRAME_AGE in (cloud.dtype.names or ())
    # Each channel as one row of cells: a contiguous copy, where ``out[c].flat[:] =`` walks a flat iterator
    # (20-40 us a channel).
    image = out.reshape(len(spec.channels), cells)
    for c, name in enumerate(spec.channels):
        if name in VIEW_DERIVED:
            image[c] = origin_channels(origin[None], (name,))[0, 0]
        elif name == "count" or (name == "recent" and not has_age):
            image[c, occupied] = np.log1p(occupied_counts)
        elif name == "intensity":
            scaled = np.maximum((cloud["intensity"][pick] - _INTENSITY_OFFSET_DB) / _INTENSITY_SCALE_DB, 0.0)
            # astype: values that keep a structured field's dtype object send ufunc.at down its slow
            # generic loop (20-40 times slower here, numpy 2.4); the row starts at zero
            np.maximum.at(image[c], flat, scaled.astype(np.float32))
        elif name == "recent":
            recent = np.bincount(flat[cloud[FRAME_AGE][pick] < RECENT_FRAMES], minlength=cells)
            image[c, occupied] = np.log1p(recent[occupied])
        elif name == "age":
            if has_age:
                image[c, occupied] = cell_mean(cloud[FRAME_AGE][pick])
        elif name == "hidden":  # depth in the front view's entries, lateral offset in the side view's, each
            # within the other view's extent (a far ghost would outweigh the body in its cell's mean)
            image[c, occupied] = cell_mean(np.concatenate([np.clip(cloud["x"][in_front] - origin[0], *VIEW_X_RANGE),
                                                           np.clip(cloud["y"][in_side] - origin[1], *VIEW_Y_RANGE)]))
        else:  # velocity
            image[c, occupied] = cell_mean(cloud["velocity"][pick])
    return out


def mirror_signs(channels, bins: int) -> np.ndarray:
    """[C, 1, 2 bins] float32: +1, and -1 on the side-view cells of the ``MIRROR_NEGATED`` channels: what
    multiplies views (raw, or normalised about zero for those channels) after the front view's columns are
    reversed to make the views of the mirrored cloud."""
    signs = np.ones((len(channels), 1, 2 * bins), dtype=np.float32)
    for c, name in enumerate(channels):
        if name in MIRROR_NEGATED:
            signs[c, :, bins:] = -1.0
    return signs


def stored_and_derived(wanted, stored) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """How ``wanted`` channels come from maps with ``stored`` ones, as training assembles its input: (the stored
    ones it takes, in ``wanted``'s order, which may leave some out; then the ones derived from the origin,
    VIEW_DERIVED), or None when ``wanted`` is not such a selection."""
    wanted = tuple(wanted)
    chosen = tuple(c for c in wanted if c in stored)
    derived = wanted[len(chosen):]
    if wanted[:len(chosen)] != chosen or any(c not in VIEW_DERIVED for c in derived):
        return None
    return chosen, derived


def origin_channels(origins: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """[N, len(names)] float32: the per-sample constant channels (VIEW_DERIVED) of views with ``origins``
    [N, 3]: ``range``, the origin's horizontal distance from the radar."""
    origins = np.asarray(origins, dtype=np.float32)
    for name in names:
        if name not in _FROM_ORIGIN:
            raise ValueError(f"'{name}' is not a channel derived from the origin; those are {VIEW_DERIVED}")
    out = np.zeros((len(origins), len(names)), dtype=np.float32)
    for k, name in enumerate(names):
        out[:, k] = _FROM_ORIGIN[name](origins)
    return out


def feature_map(cloud: np.ndarray, spec: FeatureSpec = FeatureSpec()) -> np.ndarray:
    """[channels, side, side] float32 map of one cloud (a structured array with the spec's fields)."""
    out = np.zeros((spec.points, len(spec.channels)), dtype=np.float32)
    if len(cloud):
        strongest = cloud[np.argsort(-cloud["intensity"], kind="stable")[: spec.points]]
        order = np.lexsort((strongest["z"], strongest["y"], strongest["x"]))  # x first, then y, then z
        chosen = strongest[order]
        for c, name in enumerate(spec.channels):
            out[: len(chosen), c] = chosen[name]
    return np.ascontiguousarray(out.T.reshape(len(spec.channels), spec.side, spec.side))


def centre_offsets(maps: np.ndarray, channels: tuple[str, ...], axes: str = "xyz") -> np.ndarray:
    """[N, 3] mean (x, y, z) of the real points (not the zero padding) of each map [N, C, side, side];
    zero on the axes not in ``axes`` (e.g. "xy": keep heights absolute, the floor does not move)."""
    maps = np.asarray(maps, dtype=np.float32)
    n = maps.shape[0]
    flat = maps.reshape(n, maps.shape[1], -1)
    real = np.any(flat != 0, axis=1)  # [N, points]
    xyz = flat[:, [channels.index(c) for c in ("x", "y", "z")], :]  # [N, 3, points]
    counts = np.maximum(real.sum(axis=1), 1)[:, None]
    offsets = (xyz * real[:, None, :]).sum(axis=2) / counts
    offsets[:, [axis not in axes for axis in "xyz"]] = 0.0
    return offsets


def centred(maps: np.ndarray, channels: tuple[str, ...], offsets: np.ndarray) -> np.ndarray:
    """Maps with ``offsets`` [N, 3] subtracted from the x, y, z of their real points (padding stays zero)."""
    maps = np.array(maps, dtype=np.float32, copy=True)
    n = maps.shape[0]
    flat = maps.reshape(n, maps.shape[1], -1)
    real = np.any(flat != 0, axis=1)
    for axis, name in enumerate(("x", "y", "z")):
        c = channels.index(name)
        flat[:, c, :] = np.where(real, flat[:, c, :] - offsets[:, axis:axis + 1], 0.0)
    return flat.reshape(maps.shape)


def normalise(maps: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(maps - mean) / std per channel; maps [..., channels, side, side]."""
    mean = np.asarray(mean, dtype=np.float32)[:, None, None]
    std = np.asarray(std, dtype=np.float32)[:, None, None]
    out = maps - mean  # then divided in place: one temporary array, not three
    out /= np.where(std > 0, std, np.float32(1.0))
    return out if out.dtype == np.float32 else out.astype(np.float32)


def empty_cells(mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """[C] what ``normalise`` makes of an empty cell (zero) of each channel."""
    return normalise(np.zeros((len(mean), 1, 1), dtype=np.float32), mean, std)[:, 0, 0]


# Temporal context (a model's metadata ``context_s``): the input also holds the views of the window that ended
# ``context_s`` earlier, shifted to the current centre, so that the network sees where the person was and how
# they stood then (limbs that one window misses, the direction of a movement).
CONTEXT_TOLERANCE = 0.25  # an earlier window counts if its stamp is within this fraction of context_s of the target
MAX_CONTEXT_S = 5.0


def shifted_views(maps: np.ndarray, earlier_origins: np.ndarray, origins: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """Views ``maps`` [N, C, b, 2 b] made relative to ``earlier_origins`` [N, 3], moved to be relative to
    ``origins`` [N, 3]: the front view by whole columns of its lateral (y) bins, the side view by whole columns
    of its depth (x) bins, the height unchanged; cells moved in from outside get ``fill`` [C] (the value of an
    empty cell: zero for raw maps, -mean / std for normalised ones)."""
    maps = np.asarray(maps, dtype=np.float32)
    n, channels, rows, columns = maps.shape
    b = columns // 2
    delta = np.asarray(earlier_origins, dtype=np.float64) - np.asarray(origins, dtype=np.float64)
    out = np.empty_like(maps)
    for view, axis, extent in ((slice(0, b), 1, VIEW_Y_RANGE), (slice(b, 2 * b), 0, VIEW_X_RANGE)):
        shift = np.rint(delta[:, axis] * (b / (extent[1] - extent[0]))).astype(np.int64)  # [N] bins
        source = np.arange(b)[None, :] - shift[:, None]  # [N, b]: the earlier column each column shows
        inside = (source >= 0) & (source < b)
        picked = np.take_along_axis(maps[:, :, :, view], np.clip(source, 0, b - 1)[:, None, None, :], axis=3)
        fills = np.broadcast_to(np.asarray(fill, dtype=np.float32)[None, :, None, None], picked.shape)
        out[:, :, :, view] = np.where(inside[:, None, None, :], picked, fills)
    return out


def context_indices(groups: np.ndarray, stamps_ns: np.ndarray, context_s: float) -> np.ndarray:
    """[N] index of each sample's earlier window (same group, stamp nearest to ``context_s`` before its own,
    within ``CONTEXT_TOLERANCE`` of it), -1 where there is none (a recording's first ``context_s``)."""
    groups, stamps_ns = np.asarray(groups), np.asarray(stamps_ns, dtype=np.int64)
    out = np.full(len(stamps_ns), -1, dtype=np.int64)
    lag, tolerance = int(round(context_s * 1e9)), context_s * CONTEXT_TOLERANCE * 1e9
    for group in np.unique(groups):
        members = np.flatnonzero(groups == group)
        members = members[np.argsort(stamps_ns[members], kind="stable")]
        times = stamps_ns[members]
        target = times - lag
        right = np.clip(np.searchsorted(times, target), 0, len(times) - 1)
        left = np.clip(right - 1, 0, len(times) - 1)
        nearest = np.where(np.abs(times[left] - target) < np.abs(times[right] - target), left, right)
        ok = (np.abs(times[nearest] - target) <= tolerance) & (nearest < np.arange(len(times)))
        out[members[ok]] = members[nearest[ok]]
    return out


class ContextHistory:
    """The recent windows of one stream (one person's, for several people) for a model with temporal context:
    ``push`` each window's normalised map and origin with its stamp, ``earlier`` the one ``context_s`` before a
    stamp (as ``context_indices`` picks it in training data), or None."""

    def __init__(self, context_s: float):
        self.context_s = float(context_s)
        self._entries: list[tuple[int, np.ndarray, np.ndarray]] = []

    def earlier(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        if not self._entries:
            return None
        target = stamp_ns - int(round(self.context_s * 1e9))
        # the newest of equally near ones, as context_indices picks
        stamp, features, origin = min(reversed(self._entries), key=lambda entry: abs(entry[0] - target))
        if abs(stamp - target) > self.context_s * CONTEXT_TOLERANCE * 1e9 or stamp >= stamp_ns:
            return None
        return features, origin

    def push(self, stamp_ns: int, features: np.ndarray, origin: np.ndarray) -> None:
        if self._entries and stamp_ns < self._entries[-1][0]:
            self._entries.clear()  # time went back (a replay restarted): the old windows are not earlier ones
        self._entries.append((int(stamp_ns), features, origin))
        keep_from = stamp_ns - self.context_s * (1 + 2 * CONTEXT_TOLERANCE) * 1e9
        while self._entries and self._entries[0][0] < keep_from:
            self._entries.pop(0)


def stack_context(features: np.ndarray, origins: np.ndarray, earlier: np.ndarray, earlier_origins: np.ndarray,
                  present: np.ndarray, empty: np.ndarray) -> np.ndarray:
    """The input of a model with temporal context: each sample's normalised views ``features`` [N, C, b, 2 b]
    (relative to ``origins`` [N, 3]) followed by its earlier window's, ``earlier`` [N, C, b, 2 b] relative to
    ``earlier_origins``, shifted to the sample's origin (``shifted_views``); where ``present`` [N] is False
    (no earlier window) those channels are all ``empty`` [C], the normalised value of an empty cell."""
    context = shifted_views(earlier, earlier_origins, origins, empty)
    context[~np.asarray(present, dtype=bool)] = np.asarray(empty, dtype=np.float32)[:, None, None]
    return np.concatenate([np.asarray(features, dtype=np.float32), context], axis=1)


def stack_earlier(own, idx: np.ndarray, earlier: np.ndarray | None, origins: np.ndarray,
                  empty: np.ndarray) -> np.ndarray:
    """The inputs of stored samples ``idx``: ``own(indices)``, their normalised maps, followed, when
    ``earlier`` [N] gives each sample's earlier window (an index, -1: none; ``context_indices``), by those
    windows' maps moved to the samples' ``origins`` [N, 3] (``stack_context``). None: no context."""
    x = own(idx)
    if earlier is None:
        return x
    present = earlier[idx] >= 0
    before = np.where(present, earlier[idx], idx)
    return stack_context(x, origins[idx], own(before), origins[before], present, empty)
