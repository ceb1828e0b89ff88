"""Tiny ONNX graphs built with onnx.helper whose outputs are known exactly.

Not a conftest.py: tests elsewhere import names from ``conftest`` (tests/conftest.py), and a
second module of that name would shadow it.
"""

from __future__ import annotations

import numpy as np
import onnx  # the `test` extra installs it
from onnx import TensorProto, helper, numpy_helper

OPSET = 17  # onnxruntime >= 1.16 runs it


def build_model(path, output, input_shape=(1, 3, 64, 64), gate=None, input_type=TensorProto.FLOAT,
                output_shape="same", n_inputs=1, hide_output_shape=False):
    """Write a graph: ``out = output * (gate * r + 1 - gate)``, ``r`` the max of the red channel.

    ``output`` is a constant array (the raw YOLO output); where ``gate`` is 1 the value is
    multiplied by the input's largest red value, so a red image gives exactly ``output`` and an
    image without red zeroes those entries. ``output_shape`` is the declared shape ("same":
    ``output.shape``; strings are dynamic). onnxruntime infers a constant's shape whatever is
    declared; ``hide_output_shape`` reshapes the output by a shape computed from the input's
    values, so that only its rank is known before a run.
    """
    out = np.asarray(output, dtype=np.float32)
    g = np.zeros(out.shape, np.float32) if gate is None else np.asarray(gate, dtype=np.float32)
    inputs = [helper.make_tensor_value_info(f"images{i or ''}", input_type, list(input_shape)) for i in range(n_inputs)]
    declared = list(out.shape) if output_shape == "same" else output_shape
    y = helper.make_tensor_value_info("output0", TensorProto.FLOAT, declared)
    inits = [
        numpy_helper.from_array(out, "raw"),
        numpy_helper.from_array(g, "gate"),
        numpy_helper.from_array(1 - g, "ungate"),
        numpy_helper.from_array(np.array(0, np.int64), "red"),
    ]
    nodes = [
        helper.make_node("Cast", ["images"], ["x"], to=TensorProto.FLOAT),
        helper.make_node("Gather", ["x", "red"], ["r_plane"], axis=1),
        helper.make_node("ReduceMax", ["r_plane"], ["r"], keepdims=0),
        helper.make_node("Mul", ["gate", "r"], ["gr"]),
        helper.make_node("Add", ["gr", "ungate"], ["factor"]),
        helper.make_node("Mul", ["raw", "factor"], ["y" if hide_output_shape else "output0"]),
    ]
    if hide_output_shape:
        inits += [numpy_helper.from_array(np.array(out.shape, np.int64), "shape"), numpy_helper.from_array(np.float32(0), "zero")]
        nodes += [
            helper.make_node("Mul", ["r", "zero"], ["r0"]),
            helper.make_node("Cast", ["r0"], ["i0"], to=TensorProto.INT64),
            helper.make_node("Add", ["shape", "i0"], ["shape_at_run"]),
            helper.make_node("Reshape", ["y", "shape_at_run"], ["output0"]),
        ]
    graph = helper.make_graph(nodes, "tiny_yolo", inputs, [y], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], ir_version=8)
    onnx.save(model, str(path))
    return path
