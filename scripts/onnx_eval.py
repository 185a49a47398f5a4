"""A small numpy evaluator of ONNX graphs, enough for the MLP policies scripts/export_onnx.py writes.

Debian 12 packages onnx 1.12 (no onnx.reference, which arrived in 1.13) and no onnxruntime, so the export
check runs the graph itself. It walks graph.node in order and knows exactly the operators torch.onnx.export
emits for mimicpool's policy modules (normaliser, Gemm, layer norm whole or decomposed, silu/elu/relu/tanh)
plus the shape plumbing an exporter may add; any other operator is refused by name rather than guessed.
Attributes follow the ONNX operator spec (onnx/docs/Operators.md) for opsets 9 to 17.

    import onnx_eval
    actions = onnx_eval.run(model, {"obs": obs})["actions"]
"""

import numpy as np
import onnx
from onnx import helper, numpy_helper


class UnsupportedOp(ValueError):
    pass


def _attrs(node):
    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def _opset(model):
    for o in model.opset_import:
        if o.domain in ("", "ai.onnx"):
            return o.version
    raise ValueError("the model imports no default-domain opset")


# Each op: (inputs (None where an optional input is empty), attributes, opset) -> list of outputs.


def _gemm(x, a, opset):
    A, B = x[0], x[1]
    if a.get("transA", 0):
        A = A.T
    if a.get("transB", 0):
        B = B.T
    y = a.get("alpha", 1.0) * (A @ B)
    if len(x) > 2 and x[2] is not None:
        y = y + a.get("beta", 1.0) * x[2]
    return [y.astype(A.dtype, copy=False)]


def _clip(x, a, opset):
    # Clip-6 takes min/max as attributes; from Clip-11 they are optional inputs.
    if opset < 11:
        lo, hi = a.get("min", -np.inf), a.get("max", np.inf)
    else:
        lo = x[1] if len(x) > 1 and x[1] is not None else -np.inf
        hi = x[2] if len(x) > 2 and x[2] is not None else np.inf
    return [np.clip(x[0], lo, hi).astype(x[0].dtype, copy=False)]


def _axes(x, a, opset, input_from):
    # ReduceMean (opset 18) and Unsqueeze (opset 13) moved axes from an attribute to an input.
    if opset >= input_from:
        return None if len(x) < 2 or x[1] is None else tuple(int(v) for v in x[1])
    axes = a.get("axes")
    return None if axes is None else tuple(int(v) for v in axes)


def _reduce_mean(x, a, opset):
    axes = _axes(x, a, opset, 18)
    if axes is None and opset >= 18 and a.get("noop_with_empty_axes", 0):
        return [x[0]]
    return [np.mean(x[0], axis=axes, keepdims=bool(a.get("keepdims", 1))).astype(x[0].dtype, copy=False)]


def _layer_norm(x, a, opset):
    # LayerNormalization-17: normalise over axes [axis, rank); Mean and InvStdDev are optional outputs.
    X, scale = x[0], x[1]
    axis = a.get("axis", -1) % X.ndim
    axes = tuple(range(axis, X.ndim))
    eps = a.get("epsilon", 1e-5)
    mean = X.mean(axis=axes, keepdims=True)
    inv_std = 1.0 / np.sqrt(((X - mean) ** 2).mean(axis=axes, keepdims=True) + eps)
    y = (X - mean) * inv_std * scale
    if len(x) > 2 and x[2] is not None:
        y = y + x[2]
    return [y.astype(X.dtype, copy=False), mean, inv_std]


def _elu(x, a, opset):
    alpha = a.get("alpha", 1.0)
    X = x[0]
    return [np.where(X > 0, X, alpha * np.expm1(np.minimum(X, 0))).astype(X.dtype, copy=False)]


def _sigmoid(x, a, opset):
    X = x[0]
    # 0.5 * (1 + tanh(x / 2)) is sigmoid without exp overflow for large |x|.
    return [(0.5 * (1.0 + np.tanh(0.5 * X))).astype(X.dtype, copy=False)]


def _cast(x, a, opset):
    return [x[0].astype(helper.tensor_dtype_to_np_dtype(a["to"]))]


def _shape(x, a, opset):
    shape = np.array(x[0].shape, dtype=np.int64)
    # Shape-15 slices with start/end.
    return [shape[a.get("start", 0) : a.get("end", len(shape))]]


def _unsqueeze(x, a, opset):
    axes = _axes(x, a, opset, 13)
    rank = x[0].ndim + len(axes)  # negative axes count from the end of the output
    return [np.expand_dims(x[0], tuple(sorted(v % rank for v in axes)))]


def _reshape(x, a, opset):
    X, shape = x[0], [int(v) for v in x[1]]
    if not a.get("allowzero", 0):
        # 0 copies the input's dimension at that position.
        shape = [X.shape[i] if v == 0 else v for i, v in enumerate(shape)]
    return [X.reshape(shape)]


def _constant(x, a, opset):
    # torch emits the tensor form; value_float and the other scalar forms are not used by it.
    if "value" not in a:
        raise UnsupportedOp(f"onnx_eval: Constant with attributes {sorted(a)} (only 'value' is supported)")
    return [numpy_helper.to_array(a["value"])]


def _binary(f):
    def op(x, a, opset):
        y = f(x[0], x[1])
        return [np.asarray(y).astype(np.result_type(x[0], x[1]), copy=False)]

    return op


def _div(x, a, opset):
    if np.issubdtype(x[0].dtype, np.integer):
        # Integer Div truncates toward zero in ONNX (numpy's // floors).
        return [np.trunc(np.true_divide(x[0], x[1])).astype(x[0].dtype)]
    return [np.divide(x[0], x[1]).astype(np.result_type(x[0], x[1]), copy=False)]


def _unary(f):
    def op(x, a, opset):
        return [np.asarray(f(x[0])).astype(x[0].dtype, copy=False)]

    return op


OPS = {
    "Constant": _constant,
    "Add": _binary(np.add),
    "Sub": _binary(np.subtract),
    "Mul": _binary(np.multiply),
    "Div": _div,
    "Pow": lambda x, a, opset: [np.power(x[0], x[1]).astype(x[0].dtype, copy=False)],
    "Sqrt": _unary(np.sqrt),
    "Tanh": _unary(np.tanh),
    "Relu": _unary(lambda v: np.maximum(v, 0)),
    "Sigmoid": _sigmoid,
    "Elu": _elu,
    "Clip": _clip,
    "Gemm": _gemm,
    "MatMul": lambda x, a, opset: [np.matmul(x[0], x[1])],
    "ReduceMean": _reduce_mean,
    "LayerNormalization": _layer_norm,
    "Identity": lambda x, a, opset: [x[0]],
    "Cast": _cast,
    "Shape": _shape,
    "Gather": lambda x, a, opset: [np.take(x[0], x[1], axis=a.get("axis", 0))],
    "Unsqueeze": _unsqueeze,
    "Concat": lambda x, a, opset: [np.concatenate(x, axis=a["axis"])],
    "Reshape": _reshape,
}


def check_supported(model):
    """Raises UnsupportedOp naming the first node this evaluator cannot run."""
    for node in model.graph.node:
        if node.domain not in ("", "ai.onnx") or node.op_type not in OPS:
            where = node.name or ",".join(node.output)
            raise UnsupportedOp(
                f"onnx_eval: operator {node.domain + '.' if node.domain else ''}{node.op_type} (node {where}) "
                f"is not supported; supported: {', '.join(sorted(OPS))}"
            )


def run(model: onnx.ModelProto, feeds: dict) -> dict:
    """Evaluates the main graph on `feeds` (input name -> array); returns output name -> array."""
    check_supported(model)
    opset = _opset(model)
    values = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    for inp in model.graph.input:
        if inp.name in feeds:
            values[inp.name] = np.asarray(feeds[inp.name])
        elif inp.name not in values:
            raise ValueError(f"onnx_eval: graph input {inp.name!r} is not fed")
    for node in model.graph.node:
        xs = [values[n] if n else None for n in node.input]
        outs = OPS[node.op_type](xs, _attrs(node), opset)
        for name, v in zip(node.output, outs):
            if name:
                values[name] = v
    return {o.name: values[o.name] for o in model.graph.output}
