"""Save and load a :class:`ratescale.discrete.result.Result` as one ``.npz`` file.

Layout: ``curve/<key>`` and ``field/<key>`` arrays plus ``info_json`` (the info dict as JSON).
Written through a temporary file and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from ratescale.discrete.result import Result
from ratescale.errors import ModelFileError

FORMAT = "ratescale-result-1"


def save_result(path, result: Result) -> pathlib.Path:
    """Write ``result`` to ``path`` (``.npz``); returns the path."""
    path = pathlib.Path(path)
    arrays = {f"curve/{k}": v for k, v in result.curves().items()}
    arrays.update({f"field/{k}": v for k, v in result.fields().items()})
    arrays["info_json"] = np.array(json.dumps({"format": FORMAT, **result.info}, default=float))
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_result(path) -> Result:
    """Read a file written by :func:`save_result`."""
    path = pathlib.Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            info = json.loads(str(data["info_json"]))
            curves = {k[6:]: data[k] for k in data.files if k.startswith("curve/")}
            fields = {k[6:]: data[k] for k in data.files if k.startswith("field/")}
    except (OSError, KeyError, ValueError) as err:
        raise ModelFileError(f"{path}: not a ratescale result file ({err})") from None
    if info.pop("format", None) != FORMAT:
        raise ModelFileError(f"{path}: not a ratescale result file (format != {FORMAT})")
    return Result(curves, fields, info)
