"""Several exported skeleton CNNs, and optionally their mirror images, averaged inside one ONNX model.

``combine`` builds a graph that runs every member on the input and, with
``mirror``, again on the input's mirror image (views only: the front view's
columns reversed, the side view unchanged, exactly the views of the mirrored
cloud), turns each mirrored prediction back (left and right joints swapped, y
negated) and outputs the mean of all of them. The result is an ordinary
radarpose model: one input, one output, the members' metadata, so
``pose_inference`` and ``radarpose evaluate`` run it unchanged.

Members must agree on everything their metadata says about the input (kind,
channels, sizes, normalisation, window, centring). They are compacted first
(training.compact), so that each copy runs only its live units.
"""
from __future__ import annotations

import json

import numpy as np

from radarpose_ros.core.features import VIEW_CHANNELS, VIEW_DERIVED
from radarpose_ros.core.skeleton import MIRRORED_JOINTS, NUM_JOINTS
from radarpose_ros.pose_model import METADATA_KEY
from radarpose_ros.training.compact import compact

# Metadata fields that define the input and the output frame: members must agree on all of them.
_INPUT_FIELDS = ("kind", "channels", "points", "side", "bins", "mean", "std", "window", "centre_axes",
                 "joint_names", "frame_id")
_MIRROR_INVARIANT = VIEW_CHANNELS + VIEW_DERIVED  # left-right mirroring leaves these channels' values as they are


def _metadata(model) -> dict:
    props = {p.key: p.value for p in model.metadata_props}
    if METADATA_KEY not in props:
        raise ValueError(f"a member has no '{METADATA_KEY}' metadata; not a radarpose skeleton model")
    meta = json.loads(props[METADATA_KEY])
    meta.setdefault("kind", "points")  # models from before views carry no kind
    return meta


def combine(models: list, mirror: bool = False, description: str = ""):
    """One ONNX ModelProto averaging ``models`` (ModelProtos of `radarpose train`) and, with ``mirror``,
    their predictions on the mirrored views. ValueError when the members do not fit together."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    if not models:
        raise ValueError("no member models")
    metas = [_metadata(m) for m in models]
    for k, meta in enumerate(metas[1:], start=1):
        for field in _INPUT_FIELDS:
            if meta.get(field) != metas[0].get(field):
                raise ValueError(f"member {k} differs from member 0 in '{field}': "
                                 f"{meta.get(field)!r} != {metas[0].get(field)!r}")
    opsets = {tuple((o.domain, o.version) for o in m.opset_import) for m in models}
    if len(opsets) > 1:
        raise ValueError(f"members use different opsets: {sorted(opsets)}")
    if mirror and (metas[0].get("kind") != "views" or
                   any(c not in _MIRROR_INVARIANT for c in metas[0]["channels"])):
        raise ValueError("mirroring applies to views models whose channels are all left-right invariant "
                         f"({', '.join(_MIRROR_INVARIANT)}); this one is {metas[0].get('kind')} "
                         f"{metas[0]['channels']}")
    members = [compact(m)[0] for m in models]
    graph_input = members[0].graph.input[0]
    name_in = graph_input.name
    columns = graph_input.type.tensor_type.shape.dim[3].dim_value
    nodes, initializers, outputs = [], [], []
    if mirror:
        front = columns // 2
        order = np.concatenate([np.arange(front)[::-1], np.arange(front, columns)]).astype(np.int64)
        initializers += [numpy_helper.from_array(order, "mirror/columns"),
                         numpy_helper.from_array(np.array(MIRRORED_JOINTS, np.int64), "mirror/joints"),
                         numpy_helper.from_array(np.array([[1.0, -1.0, 1.0]], np.float32), "mirror/flip_y")]
        nodes.append(helper.make_node("Gather", [name_in, "mirror/columns"], ["mirror/features"], axis=3,
                                      name="mirror/features"))
    for i, member in enumerate(members):
        prefix = f"m{i}"
        initializers += [numpy_helper.from_array(numpy_helper.to_array(t), f"{prefix}/{t.name}")
                         for t in member.graph.initializer]
        weights = {t.name for t in member.graph.initializer}
        for variant, source in (("", name_in),) + ((("mirrored", "mirror/features"),) if mirror else ()):
            scope = f"{prefix}{'/' + variant if variant else ''}"

            def rename(tensor: str) -> str:
                if tensor == name_in:
                    return source
                if tensor in weights:
                    return f"{prefix}/{tensor}"
                return f"{scope}/{tensor}" if tensor else tensor

            for node in member.graph.node:
                copy = onnx.NodeProto()
                copy.CopyFrom(node)
                copy.name = f"{scope}/{node.name}"
                copy.input[:] = [rename(t) for t in node.input]
                copy.output[:] = [rename(t) for t in node.output]
                nodes.append(copy)
            out = rename(member.graph.output[0].name)
            if variant:
                nodes += [helper.make_node("Gather", [out, "mirror/joints"], [f"{scope}/swapped"], axis=1,
                                           name=f"{scope}/swap_left_right"),
                          helper.make_node("Mul", [f"{scope}/swapped", "mirror/flip_y"], [f"{scope}/unmirrored"],
                                           name=f"{scope}/negate_y")]
                out = f"{scope}/unmirrored"
            outputs.append(out)
    initializers.append(numpy_helper.from_array(np.array(1.0 / len(outputs), np.float32), "mean/scale"))
    nodes += [helper.make_node("Sum", outputs, ["mean/sum"], name="mean/sum"),
              helper.make_node("Mul", ["mean/sum", "mean/scale"], ["joints"], name="mean/scale")]
    output = helper.make_tensor_value_info("joints", TensorProto.FLOAT, ["batch", NUM_JOINTS, 3])
    graph = helper.make_graph(nodes, "radarpose_ensemble", [graph_input], [output], initializers)
    combined = helper.make_model(graph, opset_imports=list(members[0].opset_import))
    combined.ir_version = members[0].ir_version
    combined.doc_string = (f"radarpose_ros skeleton CNN: mean of {len(members)} member(s)"
                           f"{' and their mirror images' if mirror else ''} (13 joints in radar_link)")
    meta = dict(metas[0])
    meta["data_summary"] = {**metas[0].get("data_summary", {}), "description": description or
                            metas[0].get("data_summary", {}).get("description", ""),
                            "ensemble": {"members": len(members), "mirror": bool(mirror),
                                         "member_metrics": [m.get("metrics", {}) for m in metas]}}
    entry = combined.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(meta)
    onnx.checker.check_model(combined)
    return combined
