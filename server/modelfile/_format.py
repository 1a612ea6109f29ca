"""Trained-model files on disk: JSON only (no pickle), so reading a file can never
execute code. Written with sorted keys and a fixed layout, so the same training gives
the same bytes except ``wall_time_s``.
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path
from typing import Any

from ._errors import ModelFileError

# 2: the channel map is recorded (``channel_map``, 1-based, named) instead of ``channels``.
FORMAT_VERSION = 2


def versions() -> dict[str, str]:
    """Versions of the packages a training result depends on."""
    import numba
    import numpy
    import pydantic
    import scipy
    import sklearn

    from server import __version__

    return {
        "impedance_lab": __version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "scikit_learn": sklearn.__version__,
        "pydantic": pydantic.__version__,
    }


def jsonable(v: Any) -> Any:
    """Plain JSON values: tuples -> lists, numpy scalars -> floats, non-finite -> None."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(x) for x in v]
    if hasattr(v, "tolist") and not isinstance(v, str | bytes):
        return jsonable(v.tolist())
    if isinstance(v, bool) or v is None or isinstance(v, str | int):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    raise TypeError(f"not JSON-able: {type(v).__name__}")


def dumps(doc: dict[str, Any]) -> str:
    return json.dumps(jsonable(doc), sort_keys=True, indent=1, allow_nan=False) + "\n"


def write_model(doc: dict[str, Any], path: str | Path) -> Path:
    """Write atomically (``.partial`` then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(dumps(doc))
    tmp.replace(path)
    return path


def read_model(path: str | Path) -> dict[str, Any]:
    """Parse a model file and check its method; ModelFileError names the file."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such model file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: not a JSON model file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("method") not in ("M", "B"):
        raise ModelFileError(f"{path}: method: expected 'M' or 'B'")
    return doc
