"""One onnxruntime CPU session per ONNX file, for every optional model in geolevel.

The detectors, the SPILL-contract keypoint model and the learned baseline all load their file
the same way: onnxruntime only when a model is made (the ``onnx`` extra), CPU only, a set number
of threads, no log output, one input tensor; every error names ``path``.

Examples
--------
>>> cpu_session("no/such/model.onnx")
Traceback (most recent call last):
...
geolevel.errors.MissingFileError: `path` must be an ONNX file, got no/such/model.onnx (no such file)
"""

from __future__ import annotations

from pathlib import Path

from .errors import InputError, MissingFileError, ShapeError, require
from .validate import as_int


def load_errors(ort) -> tuple[type, ...]:
    """The onnxruntime exception types a bad model file raises."""
    state = ort.capi.onnxruntime_pybind11_state
    names = ("Fail", "InvalidArgument", "InvalidGraph", "InvalidProtobuf", "NoSuchFile", "NoModel", "NotImplemented", "RuntimeException")
    return tuple(getattr(state, n) for n in names if hasattr(state, n))


def cpu_session(path, threads: int = 1):
    """``(session, input)``: an onnxruntime CPU session of ``path`` and its only input's NodeArg.

    Raises
    ------
    OptionalDependencyError
        onnxruntime is not installed (``pip install 'geolevel[onnx]'``).
    MissingFileError
        No file at ``path``.
    InputError, ShapeError
        A file onnxruntime cannot load, or a graph with more or fewer than one input.
    """
    ort = require("onnxruntime", "onnx")
    if not Path(path).is_file():
        raise MissingFileError(f"`path` must be an ONNX file, got {path} (no such file)")
    so = ort.SessionOptions()
    so.log_severity_level = 3  # errors only: the library never prints
    so.intra_op_num_threads = as_int("threads", threads, minimum=0)
    so.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except load_errors(ort) as err:
        raise InputError(f"`path` {path} is not a model onnxruntime can load: {err}") from err
    inputs = session.get_inputs()
    if len(inputs) != 1:
        raise ShapeError(f"`path` {path}: the model must have one input, got {len(inputs)} ({', '.join(i.name for i in inputs)})")
    return session, inputs[0]
