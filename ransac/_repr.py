"""Short reprs for the result classes: no 1000-element masks, only what a reader needs at a glance."""
from __future__ import annotations

import numpy as np

#: arrays with at most this many elements are printed in full (a 3x3 matrix, a line, a plane)
MAX_PRINTED = 16


def short(value) -> str:
    """A compact text for one field: small arrays in full (4 significant digits), others as a summary."""
    if isinstance(value, np.ndarray):
        if value.dtype == bool:
            return f"<bool {value.shape}, {int(value.sum())} True>"
        if value.size <= MAX_PRINTED:
            return np.array2string(value, precision=4, separator=", ", suppress_small=True).replace("\n", "")
        return f"<{value.dtype} {value.shape}>"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return f"{{{len(value)} entries}}"
    return repr(value)


def result_repr(obj, names) -> str:
    """``Cls(name=value, ...)`` for the listed attribute names."""
    parts = ", ".join(f"{n}={short(getattr(obj, n))}" for n in names)
    return f"{type(obj).__name__}({parts})"
