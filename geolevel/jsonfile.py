"""Reading JSON files with errors that name the file; the one place that parses JSON files.

Examples
--------
>>> read_json("/nonexistent/cam.json", what="camera file")
Traceback (most recent call last):
...
geolevel.errors.MissingFileError: camera file /nonexistent/cam.json does not exist
"""

from __future__ import annotations

import json
from pathlib import Path

from .errors import DatasetError, MissingFileError


def read_json(path, *, what: str = "", error=DatasetError, required: bool = True, unique_keys: bool = False):
    """Parsed JSON of ``path``; None when absent and not ``required``.

    Parameters
    ----------
    what : str
        What the file is, for the missing-file message ("camera file").
    error : exception class
        Raised (with the path) when the file is not valid JSON, or with ``unique_keys`` when an
        object gives a key twice (a dict keeps only the last: the first would be lost silently).

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "p.json"
    >>> _ = p.write_text('{"a": 1, "a": 2}')
    >>> read_json(p)
    {'a': 2}
    >>> read_json(p, unique_keys=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: .../p.json: key 'a' is given twice
    """
    path = Path(path)
    if not path.is_file():
        if required:
            raise MissingFileError(f"{what + ' ' if what else ''}{path} does not exist")
        return None
    repeated = []

    def pairs(items):
        seen = set()
        for k, _ in items:
            if k in seen:
                repeated.append(k)
            seen.add(k)
        return dict(items)

    try:
        data = json.loads(path.read_text(), object_pairs_hook=pairs if unique_keys else None)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise error(f"{path}: not valid JSON: {err}") from err
    if repeated:
        raise error(f"{path}: key {repeated[0]!r} is given twice")
    return data


def json_text(data, indent: int = 1) -> str:
    """``data`` as strict JSON text: NaN and infinities become null, numpy numbers and arrays plain ones.

    Python's `json.dumps` writes bare ``NaN`` tokens, which strict parsers (JavaScript's, jq)
    refuse; a figure with no value (the median of no estimate) is ``null`` here.

    Examples
    --------
    >>> import numpy as np
    >>> json_text({"median": float("nan"), "n": np.int64(0), "xy": np.array([1.5, np.inf])}, indent=None)
    '{"median": null, "n": 0, "xy": [1.5, null]}'
    """
    import math

    import numpy as np

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, np.generic):
            return clean(v.item())
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return json.dumps(clean(data), indent=indent, allow_nan=False, default=float)
