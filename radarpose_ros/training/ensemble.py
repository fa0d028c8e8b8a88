"""Several exported skeleton CNNs, and optionally their mirror images, averaged inside one ONNX model.

``combine`` builds a graph that runs every member on the input and, with
``mirror``, also on the input's mirror image (views only: the front view's
columns reversed, the side view unchanged, exactly the views of the mirrored
cloud; both in one batch of twice the size, one pass of the network), turns each
mirrored prediction back (left and right joints swapped, y negated) and outputs
the mean of all of them. The result is an ordinary
radarpose model: one input, one output, the members' metadata, so
``pose_inference`` and ``radarpose evaluate`` run it unchanged.

Members must agree on what their metadata says about the input (kind, sizes,
window, centring); their channels may be a subset of the widest member's (which
the combined model takes, normalised as that member is): a model trained with
the views' ``range`` channel and one trained without it can be combined. A
member trained on other data, and so normalised with other statistics, gets its
own normalisation back inside the graph, a per-channel scale and shift of the
combined input. They are compacted first (training.compact), so
that each copy runs only its live units.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.pose.features import MIRROR_NEGATED, mirror_signs
from radarpose_ros.core.pose.model import METADATA_KEY, ModelMetadata
from radarpose_ros.core.pose.skeleton import MIRRORED_JOINTS, NUM_JOINTS
from radarpose_ros.core.pose.smoothing import check_weight
from radarpose_ros.training.compact import compact_or_flush

# Metadata fields that define the input and the output frame: members must agree on all of them. Their
# channels may be a subset of the widest member's, normalised with statistics of their own.
_INPUT_FIELDS = ("kind", "points", "side", "bins", "window", "centre_axes", "context_s", "joint_names", "frame_id")


def _metadata(model) -> ModelMetadata:
    props = {p.key: p.value for p in model.metadata_props}
    if METADATA_KEY not in props:
        raise ValueError(f"a member has no '{METADATA_KEY}' metadata; not a radarpose skeleton model")
    try:
        return ModelMetadata.from_json(props[METADATA_KEY])
    except (ValueError, TypeError) as error:
        raise ValueError(f"a member's radarpose metadata is unreadable ({error})") from None


def _divisor(std) -> np.ndarray:
    std = np.asarray(std, dtype=np.float64)
    return np.where(std > 0, std, 1.0)  # as core.pose.features.normalise divides


def _input_layout(metas: list[ModelMetadata]) -> tuple[int, list[list[int] | None],
                                                     list[tuple[np.ndarray, np.ndarray] | None]]:
    """(the widest member, for each member the indices of its channels in the widest one's, None when it
    reads them all, and the per-channel (scale, shift) that turns the widest member's normalised input into
    its own, None when they normalise alike). ValueError when the members' inputs do not fit together."""
    for k, meta in enumerate(metas[1:], start=1):
        for field in _INPUT_FIELDS:
            if getattr(meta, field) != getattr(metas[0], field):
                raise ValueError(f"member {k} differs from member 0 in '{field}': "
                                 f"{getattr(meta, field)!r} != {getattr(metas[0], field)!r}")
    widest = max(range(len(metas)), key=lambda k: len(metas[k].channels))
    channels = metas[widest].channels
    picks: list[list[int] | None] = []
    affines: list[tuple[np.ndarray, np.ndarray] | None] = []
    for k, meta in enumerate(metas):
        if any(c not in channels for c in meta.channels):
            raise ValueError(f"member {k}'s channels {meta.channels} are not among member {widest}'s {channels}")
        index = [channels.index(c) for c in meta.channels]
        # With temporal context the input holds the channels twice (now, then the earlier window), normalised alike.
        copies = 2 if meta.context_s else 1
        layout = [i + copy * len(channels) for copy in range(copies) for i in index]
        picks.append(None if layout == list(range(copies * len(channels))) else layout)
        # raw = x_w * std_w + mean_w, and the member wants (raw - mean_k) / std_k.
        mean_w, std_w = np.asarray(metas[widest].mean, np.float64)[index], _divisor(metas[widest].std)[index]
        mean_k, std_k = np.asarray(meta.mean, np.float64), _divisor(meta.std)
        if np.allclose(mean_k, mean_w, rtol=1e-6, atol=0) and np.allclose(std_k, std_w, rtol=1e-6, atol=0):
            affines.append(None)
        else:
            shape = (len(layout), 1, 1)
            affines.append((np.tile(std_w / std_k, copies).astype(np.float32).reshape(shape),
                            np.tile((mean_w - mean_k) / std_k, copies).astype(np.float32).reshape(shape)))
    return widest, picks, affines


def _copied_nodes(member, prefix: str, source: str) -> tuple[list, str]:
    """The member's nodes reading ``source`` instead of its input, their tensors and weights renamed into
    ``prefix``; returns (nodes, the name of their output)."""
    import onnx

    member_input = member.graph.input[0].name
    weights = {t.name for t in member.graph.initializer}

    def rename(tensor: str) -> str:
        if tensor == member_input:
            return source
        if tensor in weights:
            return f"{prefix}/{tensor}"
        return f"{prefix}/{tensor}" if tensor else tensor

    nodes = []
    for node in member.graph.node:
        copy = onnx.NodeProto()
        copy.CopyFrom(node)
        copy.name = f"{prefix}/{node.name}"
        copy.input[:] = [rename(t) for t in node.input]
        copy.output[:] = [rename(t) for t in node.output]
        nodes.append(copy)
    return nodes, rename(member.graph.output[0].name)


def _with_metadata(model, meta: ModelMetadata, description: str, smoothing: float, ensemble: dict | None = None):
    """``model`` with ``meta`` as its radarpose metadata, updated: the description when one is given, the
    recommended smoothing when one is given (0: keep), the ensemble summary when there is one."""
    summary = {**meta.data_summary, "description": description or meta.data_summary.get("description", "")}
    changes = {}
    if ensemble is not None:
        summary["ensemble"] = ensemble
        # A height adaptation is fitted to one model's predictions (tools/height_fit.py): a new mean has others.
        changes["height_adaptation"] = {}
    meta = dataclasses.replace(meta, data_summary=summary,
                               smoothing=check_weight(smoothing) if smoothing else meta.smoothing, **changes)
    return _set_metadata(model, meta)


def _set_metadata(model, meta: ModelMetadata):
    """``model`` with ``meta`` as its one radarpose metadata entry (any previous one replaced)."""
    kept = [entry for entry in model.metadata_props if entry.key != METADATA_KEY]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, meta.to_json()
    return model


def combine(models: list, mirror: bool | list[int] = False, description: str = "", smoothing: float = 0.0):
    """One ONNX ModelProto averaging ``models`` (ModelProtos of `radarpose train`) and, with ``mirror``,
    their predictions on the mirrored views: True for every member, or the indices of the members to
    mirror (each prediction counts once in the mean). ``smoothing``: the weight over the stream that the
    combined model recommends (ModelMetadata.smoothing; 0: the widest member's). One member and no mirror:
    that member (compacted) with the new description and smoothing. ValueError when the members do not
    fit together."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    if not models:
        raise ValueError("no member models")
    mirrored = set(range(len(models))) if mirror is True else set(mirror or ())
    if mirrored - set(range(len(models))):
        raise ValueError(f"members to mirror {sorted(mirrored)} are not all among the {len(models)} members")
    metas = [_metadata(m) for m in models]
    widest, picks, affines = _input_layout(metas)  # the combined input: the widest member's channels
    opsets = {tuple((o.domain, o.version) for o in m.opset_import) for m in models}
    if len(opsets) > 1:
        raise ValueError(f"members use different opsets: {sorted(opsets)}")
    # Every views channel (counts, intensities, radial velocities, range) keeps its value in the mirror image
    # but the MIRROR_NEGATED ones, whose side-view cells change sign: training normalises those about zero.
    if mirrored and metas[0].kind != "views":
        raise ValueError(f"mirroring applies to views models; this one is {metas[0].kind} {metas[0].channels}")
    for k in sorted(mirrored):
        off_zero = {name: mean for name, mean in zip(metas[k].channels, metas[k].mean)
                    if name in MIRROR_NEGATED and mean != 0.0}
        if off_zero:
            raise ValueError(f"member {k} normalises {sorted(off_zero)} about {list(off_zero.values())}, not zero: "
                             "its mirror image cannot be made by changing their sign")
    members = []
    for i, (model, meta) in enumerate(zip(models, metas)):
        if "ensemble" in meta.data_summary:
            raise ValueError(f"member {i}: an ensemble already, of {meta.data_summary['ensemble'].get('members')} "
                             "(combine the original members instead of an ensemble)")
        members.append(compact_or_flush(model)[0])
    if len(members) == 1 and not mirrored:  # a mean of one is the model itself: only its metadata may change
        single = members[0]
        single.doc_string = "radarpose_ros skeleton CNN: the model itself with new metadata (a mean of one)"
        return _with_metadata(single, metas[0], description, smoothing)
    graph_input = members[widest].graph.input[0]
    name_in = graph_input.name
    nodes, initializers, outputs = [], [], []
    if mirrored:
        columns = graph_input.type.tensor_type.shape.dim[3].dim_value
        front = columns // 2
        # The front view's columns reversed by a Slice of step -1 (onnxruntime's Gather along the last axis
        # took 0.09 of the network's 0.8 ms a frame), the side view as it is.
        far = np.iinfo(np.int64).max
        initializers += [numpy_helper.from_array(np.array([front - 1], np.int64), "mirror/front_first"),
                         numpy_helper.from_array(np.array([-far], np.int64), "mirror/front_past"),
                         numpy_helper.from_array(np.array([front], np.int64), "mirror/side_first"),
                         numpy_helper.from_array(np.array([far], np.int64), "mirror/side_past"),
                         numpy_helper.from_array(np.array([3], np.int64), "mirror/column_axis"),
                         numpy_helper.from_array(np.array([-1], np.int64), "mirror/reverse"),
                         numpy_helper.from_array(np.array(MIRRORED_JOINTS, np.int64), "mirror/joints"),
                         numpy_helper.from_array(np.array([[1.0, -1.0, 1.0]], np.float32), "mirror/flip_y"),
                         numpy_helper.from_array(np.array([2, -1, NUM_JOINTS, 3], np.int64), "mirror/halves"),
                         numpy_helper.from_array(np.array(0, np.int64), "mirror/first"),
                         numpy_helper.from_array(np.array(1, np.int64), "mirror/second")]
    for i, member in enumerate(members):
        prefix = f"m{i}"
        initializers += [numpy_helper.from_array(numpy_helper.to_array(t), f"{prefix}/{t.name}")
                         for t in member.graph.initializer]
        source = name_in
        if picks[i] is not None:  # this member reads a subset of the channels
            initializers.append(numpy_helper.from_array(np.array(picks[i], np.int64), f"{prefix}/channels"))
            nodes.append(helper.make_node("Gather", [source, f"{prefix}/channels"], [f"{prefix}/input"], axis=1,
                                          name=f"{prefix}/channels"))
            source = f"{prefix}/input"
        if affines[i] is not None:  # this member was normalised with other statistics
            initializers += [numpy_helper.from_array(affines[i][0], f"{prefix}/renormalise_scale"),
                             numpy_helper.from_array(affines[i][1], f"{prefix}/renormalise_shift")]
            nodes += [helper.make_node("Mul", [source, f"{prefix}/renormalise_scale"], [f"{prefix}/scaled"],
                                       name=f"{prefix}/renormalise_scale"),
                      helper.make_node("Add", [f"{prefix}/scaled", f"{prefix}/renormalise_shift"],
                                       [f"{prefix}/renormalised"], name=f"{prefix}/renormalise_shift")]
            source = f"{prefix}/renormalised"
        if i not in mirrored:
            copied, out = _copied_nodes(member, prefix, source)
            nodes += copied
            outputs.append(out)
            continue
        # The views and their mirror image in one batch of twice the size, one pass of the network (a
        # batch of two costs less than two batches of one); then the halves apart, the mirror's turned back.
        nodes += [helper.make_node("Slice", [source, "mirror/front_first", "mirror/front_past", "mirror/column_axis",
                                             "mirror/reverse"], [f"{prefix}/front_reversed"], name=f"{prefix}/mirror_front"),
                  helper.make_node("Slice", [source, "mirror/side_first", "mirror/side_past", "mirror/column_axis"],
                                   [f"{prefix}/side"], name=f"{prefix}/side"),
                  helper.make_node("Concat", [f"{prefix}/front_reversed", f"{prefix}/side"], [f"{prefix}/mirrored"],
                                   axis=3, name=f"{prefix}/mirror")]
        mirrored_input = f"{prefix}/mirrored"
        signs = mirror_signs(metas[i].channels, front)
        if (signs < 0).any():
            channel_copies = 2 if metas[i].context_s else 1
            initializers.append(numpy_helper.from_array(np.tile(signs, (channel_copies, 1, 1)), f"{prefix}/mirror_signs"))
            nodes.append(helper.make_node("Mul", [mirrored_input, f"{prefix}/mirror_signs"], [f"{prefix}/mirrored_signed"],
                                          name=f"{prefix}/mirror_signs"))
            mirrored_input = f"{prefix}/mirrored_signed"
        nodes.append(helper.make_node("Concat", [source, mirrored_input], [f"{prefix}/both"], axis=0,
                                      name=f"{prefix}/both"))
        copied, out = _copied_nodes(member, prefix, f"{prefix}/both")
        nodes += copied
        nodes += [helper.make_node("Reshape", [out, "mirror/halves"], [f"{prefix}/halves"], name=f"{prefix}/halves"),
                  helper.make_node("Gather", [f"{prefix}/halves", "mirror/first"], [f"{prefix}/direct"], axis=0,
                                   name=f"{prefix}/direct"),
                  helper.make_node("Gather", [f"{prefix}/halves", "mirror/second"], [f"{prefix}/of_mirror"], axis=0,
                                   name=f"{prefix}/of_mirror"),
                  helper.make_node("Gather", [f"{prefix}/of_mirror", "mirror/joints"], [f"{prefix}/swapped"], axis=1,
                                   name=f"{prefix}/swap_left_right"),
                  helper.make_node("Mul", [f"{prefix}/swapped", "mirror/flip_y"], [f"{prefix}/unmirrored"],
                                   name=f"{prefix}/negate_y")]
        outputs += [f"{prefix}/direct", f"{prefix}/unmirrored"]
    initializers.append(numpy_helper.from_array(np.array(1.0 / len(outputs), np.float32), "mean/scale"))
    nodes += [helper.make_node("Sum", outputs, ["mean/sum"], name="mean/sum"),
              helper.make_node("Mul", ["mean/sum", "mean/scale"], ["joints"], name="mean/scale")]
    output = helper.make_tensor_value_info("joints", TensorProto.FLOAT, ["batch", NUM_JOINTS, 3])
    graph = helper.make_graph(nodes, "radarpose_ensemble", [graph_input], [output], initializers)
    combined = helper.make_model(graph, opset_imports=list(members[0].opset_import))
    combined.ir_version = max(m.ir_version for m in members)
    combined.doc_string = (f"radarpose_ros skeleton CNN: mean of {len(outputs)} predictions by {len(members)} "
                           f"member(s), {len(mirrored)} of them also on the mirrored views (13 joints in radar_link)")
    ensemble = {"members": len(members), "mirrored": sorted(mirrored), "member_metrics": [m.metrics for m in metas]}
    combined = _with_metadata(combined, metas[widest], description, smoothing, ensemble)
    onnx.checker.check_model(combined)
    return combined


def with_metadata_changes(model, **changes):
    """``model`` (a ModelProto with radarpose metadata) with those ModelMetadata fields replaced, graph
    untouched (e.g. ``height_adaptation`` from tools/height_fit.py)."""
    return _set_metadata(model, dataclasses.replace(_metadata(model), **changes))
