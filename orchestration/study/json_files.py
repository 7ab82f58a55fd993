"""JSON files as other tools read them: strict JSON (RFC 8259 has no NaN or Infinity), written
whole or not at all.

A number that is not finite (the error of a run that diverged, a settle time never reached) is
written as ``null``; the run's ``status`` and ``error`` say why. Python's ``json`` would write
``NaN`` / ``Infinity``, which ``jq``, JavaScript and most JSON libraries refuse.
"""

import json
import math
import os
from pathlib import Path


def strict(value):
    """``value`` with every non-finite float as None and numpy values as Python's."""
    if isinstance(value, float):                   # numpy.float64 is a float too
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if hasattr(value, "tolist"):                   # numpy arrays and the other numpy scalars
        return strict(value.tolist())
    return value


def dumps(data, **options) -> str:
    """``data`` as strict JSON text (``options`` as for :func:`json.dumps`)."""
    return json.dumps(strict(data), allow_nan=False, **options)


def write_json(path, data, sort_keys=False, indent=2) -> None:
    """Write ``data`` as strict JSON through a temporary file and a rename: never half a file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(dumps(data, indent=indent, sort_keys=sort_keys) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
