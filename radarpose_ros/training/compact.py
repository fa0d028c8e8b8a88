"""Remove the units that training left dead from an exported skeleton CNN, and flush tiny weights to zero.

Adam with an L2 penalty (the study's recipe) drives the weights of units that
stopped contributing towards zero geometrically: the shipped views model had
450 of its 512 first dense units and 32 of the 96 last convolution channels
with every weight below 1e-20, and 1.6 k weights of that convolution near
1e-38. Such weights cost twice: the dead units are computed every frame, and
products of tiny weights are subnormal floats, which the CPU handles in
microcode (that convolution took 356 us instead of 70 us per frame).

``compact`` works on the ONNX graph (it needs ``onnx`` and NumPy, not torch),
so models exported earlier can be compacted too. It accepts the chains that
``radarpose train`` exports: Conv or Gemm layers, each followed by any of Relu,
MaxPool and Flatten, then a final Gemm (and a Reshape). A unit whose weights
are all below ``tol`` in magnitude outputs a constant (its activated bias)
whatever the input; it is removed, with that constant folded into the next
layer's bias when the next layer is dense (a convolution's zero padding would
make the fold inexact at the borders, so there only units whose constant is
below ``tol`` go). The network's output changes by at most ``tol`` times the
sum of the absolute activations the removed weights met: nothing measurable
at float32 precision (``max_output_change`` reports it on given inputs).
"""
from __future__ import annotations

import dataclasses

import numpy as np

TOLERANCE = 1e-20
_BETWEEN = ("Relu", "MaxPool", "Flatten")


@dataclasses.dataclass
class CompactionReport:
    units_before: list[int]  # output units (channels) of each layer but the last
    units_after: list[int]
    flushed_weights: int  # weights below the tolerance set to exactly zero

    def summary(self) -> str:
        layers = ", ".join(f"{a} of {b}" for a, b in zip(self.units_after, self.units_before))
        return f"units kept per layer: {layers}; {self.flushed_weights} tiny weights flushed to zero"


@dataclasses.dataclass
class _Layer:
    node: object  # a Conv or Gemm NodeProto: inputs (x, weight, bias)
    relu: bool = False  # a Relu follows (before the next layer)

    @property
    def kind(self) -> str:
        return self.node.op_type

    @property
    def weight(self) -> str:
        return self.node.input[1]

    @property
    def bias(self) -> str:
        return self.node.input[2]


def _layers(graph) -> list[_Layer]:
    """The chain's layers in order; ValueError when the graph is not such a chain."""
    from onnx import helper

    layers: list[_Layer] = []
    for node in graph.node:
        if node.op_type in ("Conv", "Gemm"):
            if len(node.input) != 3:
                raise ValueError(f"{node.op_type} {node.name} has no bias input; not a chain `radarpose train` exports")
            attributes = {a.name: helper.get_attribute_value(a) for a in node.attribute}
            if node.op_type == "Gemm" and (attributes.get("transB", 0) != 1 or attributes.get("transA", 0) != 0 or
                                           attributes.get("alpha", 1.0) != 1.0 or attributes.get("beta", 1.0) != 1.0):
                raise ValueError(f"Gemm {node.name} is not a plain dense layer (transB=1, alpha=beta=1)")
            if node.op_type == "Conv" and attributes.get("group", 1) != 1:
                raise ValueError(f"Conv {node.name} is grouped; not supported")
            if layers and layers[-1].kind == "Gemm" and node.op_type == "Conv":
                raise ValueError("a convolution after a dense layer; not a chain `radarpose train` exports")
            layers.append(_Layer(node))
        elif node.op_type in _BETWEEN:
            if not layers:
                continue
            if node.op_type == "Relu":
                layers[-1].relu = True
        elif node.op_type in ("Constant", "Reshape"):
            continue
        else:
            raise ValueError(f"operator {node.op_type} ({node.name}) is not part of a chain `radarpose train` exports")
    if len(layers) < 2 or layers[-1].kind != "Gemm":
        raise ValueError("the graph does not end in dense layers; not a chain `radarpose train` exports")
    return layers


def compact(model, tol: float = TOLERANCE):
    """(compacted copy of the ONNX ``model`` (a ModelProto), CompactionReport). Metadata is kept."""
    import onnx
    from onnx import numpy_helper

    model = onnx.ModelProto.FromString(model.SerializeToString())
    graph = model.graph
    layers = _layers(graph)
    arrays = {init.name: numpy_helper.to_array(init).copy() for init in graph.initializer}
    before, after = [], []
    for layer, following in zip(layers[:-1], layers[1:]):
        w, b = arrays[layer.weight], arrays[layer.bias]
        w_next, b_next = arrays[following.weight], arrays[following.bias]
        units = w.shape[0]
        dead = np.all(np.abs(w.reshape(units, -1)) < tol, axis=1)
        constant = np.maximum(b, 0.0) if layer.relu else b  # a dead unit's output, whatever the input
        if following.kind == "Gemm":
            if w_next.shape[1] % units:
                raise ValueError(f"{following.node.name} has {w_next.shape[1]} inputs, not a multiple of "
                                 f"{units} units")
            spread = w_next.shape[1] // units  # flattened positions per channel (NCHW order)
            columns = w_next.reshape(w_next.shape[0], units, spread)
            b_next = b_next + (columns[:, dead, :].sum(axis=2) * constant[dead]).sum(axis=1).astype(b_next.dtype)
            keep = ~dead
            w_next = columns[:, keep, :].reshape(w_next.shape[0], -1)
        else:  # a convolution: its zero padding sees 0, not the constant, at the borders
            keep = ~(dead & (np.abs(constant) < tol))
            w_next = w_next[:, keep]
        if not keep.any():
            raise ValueError(f"every unit of {layer.node.name} is dead: a broken model, nothing to compact")
        arrays[layer.weight], arrays[layer.bias] = w[keep], b[keep]
        arrays[following.weight], arrays[following.bias] = w_next, b_next
        before.append(int(units))
        after.append(int(keep.sum()))
    flushed = _flush(arrays, tol)
    _replace_initializers(graph, arrays)
    del graph.value_info[:]  # intermediate shapes changed; onnxruntime infers them
    onnx.checker.check_model(model)
    return model, CompactionReport(before, after, flushed)


def _flush(arrays: dict[str, np.ndarray], tol: float) -> int:
    """Set the float values below ``tol`` in magnitude to exactly zero, in place; returns how many."""
    flushed = 0
    for values in arrays.values():
        if values.dtype.kind == "f":
            tiny = (values != 0) & (np.abs(values) < tol)
            flushed += int(tiny.sum())
            values[tiny] = 0
    return flushed


def _replace_initializers(graph, arrays: dict[str, np.ndarray]) -> None:
    """``graph``'s weights replaced by ``arrays`` of the same names."""
    from onnx import numpy_helper

    replaced = [numpy_helper.from_array(np.ascontiguousarray(arrays[init.name]), init.name)
                for init in graph.initializer]
    del graph.initializer[:]
    graph.initializer.extend(replaced)


def flush_tiny(model, tol: float = TOLERANCE):
    """(copy of the ONNX ``model`` with its weights below ``tol`` set to zero, CompactionReport with no units
    removed): for graphs that are not a chain ``compact`` understands (the integral head's)."""
    import onnx
    from onnx import numpy_helper

    model = onnx.ModelProto.FromString(model.SerializeToString())
    arrays = {init.name: numpy_helper.to_array(init).copy() for init in model.graph.initializer}
    flushed = _flush(arrays, tol)
    _replace_initializers(model.graph, arrays)
    return model, CompactionReport([], [], flushed)


def compact_or_flush(model, tol: float = TOLERANCE):
    """``compact`` for the chains of layers ``radarpose train`` exports with the dense heads; ``flush_tiny`` for
    any other graph (the integral head's: its maps are not a chain, no units are removed)."""
    try:
        _layers(model.graph)
    except ValueError:
        return flush_tiny(model, tol)
    return compact(model, tol)


def max_output_change(original, compacted, inputs: np.ndarray) -> float:
    """Largest absolute difference between the two models' outputs on ``inputs`` (onnxruntime, CPU)."""
    import onnxruntime as ort

    outputs = []
    for model in (original, compacted):
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        session = ort.InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])
        outputs.append(session.run(None, {session.get_inputs()[0].name: inputs.astype(np.float32)})[0])
    return float(np.max(np.abs(outputs[0] - outputs[1]))) if inputs.size else 0.0
