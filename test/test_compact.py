"""Compaction of exported CNNs: dead units removed, constants folded, tiny weights flushed, outputs kept."""
from __future__ import annotations

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from radarpose_ros.paths import config_path
from radarpose_ros.training.compact import compact, max_output_change


def chain(weights: dict[str, np.ndarray], extra_node=None):
    """Conv(2->4) Relu MaxPool Conv(4->3) Relu Flatten Gemm(->5) Relu Gemm(->6) on [batch, 2, 4, 4]."""
    nodes = [
        helper.make_node("Conv", ["x", "c1w", "c1b"], ["c1"], kernel_shape=[3, 3], pads=[1, 1, 1, 1]),
        helper.make_node("Relu", ["c1"], ["r1"]),
        helper.make_node("MaxPool", ["r1"], ["p1"], kernel_shape=[2, 2], strides=[2, 2]),
        helper.make_node("Conv", ["p1", "c2w", "c2b"], ["c2"], kernel_shape=[3, 3], pads=[1, 1, 1, 1]),
        helper.make_node("Relu", ["c2"], ["r2"]),
        helper.make_node("Flatten", ["r2"], ["f"], axis=1),
        helper.make_node("Gemm", ["f", "g1w", "g1b"], ["g1"], transB=1),
        helper.make_node("Relu", ["g1"], ["r3"]),
        helper.make_node("Gemm", ["r3", "g2w", "g2b"], ["y"], transB=1),
    ]
    if extra_node is not None:
        nodes.append(extra_node)
    graph = helper.make_graph(
        nodes, "chain", [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", 2, 4, 4])],
        [helper.make_tensor_value_info(nodes[-1].output[0], TensorProto.FLOAT, ["batch", 6])],
        [numpy_helper.from_array(v.astype(np.float32), k) for k, v in weights.items()])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 9
    entry = model.metadata_props.add()
    entry.key, entry.value = "radarpose", "{}"
    return model


def planted_weights():
    rng = np.random.default_rng(3)
    w = {"c1w": rng.standard_normal((4, 2, 3, 3)), "c1b": rng.standard_normal(4) * 0.1,
         "c2w": rng.standard_normal((3, 4, 3, 3)), "c2b": rng.standard_normal(3) * 0.1,
         "g1w": rng.standard_normal((5, 3 * 2 * 2)), "g1b": rng.standard_normal(5) * 0.1,
         "g2w": rng.standard_normal((6, 5)), "g2b": rng.standard_normal(6)}
    w["c1w"][1] = 1e-30  # dead, output relu(-0.4) = 0: removed
    w["c1b"][1] = -0.4
    w["c1w"][2] = 1e-33  # dead, output 0.3 everywhere: kept, a convolution follows (its padding sees 0)
    w["c1b"][2] = 0.3
    w["c2w"][0] = 2e-31  # dead, output 0.7: removed, folded into the dense layer's bias
    w["c2b"][0] = 0.7
    w["g1w"][3] = -1e-25  # dead, output 0.5: removed, folded into the last layer's bias
    w["g1b"][3] = 0.5
    w["g2w"][4, 2] = 3e-38  # a subnormal weight in a live unit: flushed to zero
    return w


def test_dead_units_are_removed_and_their_constants_folded():
    original = chain(planted_weights())
    compacted, report = compact(original)
    assert report.units_before == [4, 3, 5] and report.units_after == [3, 2, 4]
    assert report.flushed_weights > 0
    shapes = {init.name: tuple(init.dims) for init in compacted.graph.initializer}
    assert shapes["c1w"] == (3, 2, 3, 3) and shapes["c2w"] == (2, 3, 3, 3)
    assert shapes["g1w"] == (4, 2 * 2 * 2) and shapes["g2w"] == (6, 4)
    values = {init.name: numpy_helper.to_array(init) for init in compacted.graph.initializer}
    assert not np.any((values["g2w"] != 0) & (np.abs(values["g2w"]) < 1e-20))
    assert [(p.key, p.value) for p in compacted.metadata_props] == [("radarpose", "{}")]
    inputs = np.random.default_rng(4).standard_normal((32, 2, 4, 4)).astype(np.float32)
    assert max_output_change(original, compacted, inputs) < 1e-5


def test_a_graph_that_is_not_a_plain_chain_is_refused():
    model = chain(planted_weights(), helper.make_node("Add", ["y", "y"], ["z"]))
    with pytest.raises(ValueError, match="operator Add"):
        compact(model)
    weights = planted_weights()
    weights["c1w"][:] = 0.0  # every unit of the first layer dead, with no output
    weights["c1b"][:] = -0.1
    with pytest.raises(ValueError, match="every unit"):
        compact(chain(weights))


@pytest.mark.parametrize("name", ["pose_sim.onnx", "pose_mars.onnx", "pose_motion.onnx", "pose_varied.onnx"])
def test_the_shipped_models_are_compact(name):
    """A model shipped without compaction runs its dead units (and subnormal products) every frame. An
    ensemble (training.ensemble) is not a chain itself: its members were compacted when it was made."""
    import json

    model = onnx.load(str(config_path(f"models/{name}")))
    for init in model.graph.initializer:
        values = numpy_helper.to_array(init)
        if values.dtype.kind == "f":
            assert not np.any((values != 0) & (np.abs(values) < 1e-20)), init.name
    summary = json.loads({p.key: p.value for p in model.metadata_props}["radarpose"]).get("data_summary", {})
    if "ensemble" not in summary:
        _, report = compact(model)
        assert report.units_after == report.units_before and report.flushed_weights == 0
