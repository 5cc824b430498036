"""Arrow columns of a recording's record batches as numpy arrays (a column holds one list per row)."""
from __future__ import annotations

import numpy as np


def list_parts(col):
    """(valid (R,), offsets (R+1,), child array) of an Arrow list column (one list per row)."""
    valid = np.asarray(col.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
    offsets = np.asarray(col.offsets.to_numpy(zero_copy_only=False), dtype=np.int64)
    return valid, offsets, col.values


def fixed_floats(child, width: int) -> np.ndarray:
    """A fixed_size_list<float>[width] array as (n, width) float64."""
    return np.asarray(child.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, width)


def time_seconds(col) -> np.ndarray:
    import pyarrow as pa

    arr = col.cast(pa.int64()) if not pa.types.is_integer(col.type) else col
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=np.float64) * 1e-9


def first_rows_fixed(col, width):
    """Per row: first instance as (width,) (NaN where the row has none) -> (R, width)."""
    valid, off, child = list_parts(col)
    vals = fixed_floats(child, width)
    out = np.full((len(valid), width), np.nan)
    has = valid & (off[1:] > off[:-1])
    out[has] = vals[off[:-1][has]]
    return out, has
