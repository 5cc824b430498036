"""Time series ``stats/<name>`` (Scalars on the frame timeline): styled once (legend name and colour from
:data:`vo.recording.style.SERIES_STYLE`), and their finite maxima kept for the final blueprint's y ranges."""
from __future__ import annotations

import math

import numpy as np

from vo.recording.style import SERIES_STYLE
from vo.viz import ENTITY


class TimeSeries:
    def __init__(self, rr, rec, buffer):
        self._rr, self._rec, self._buffer = rr, rec, buffer
        self.maxima: dict[str, float] = {}
        self._styled: set[str] = set()

    def _style(self, name: str) -> None:
        if name in self._styled:
            return
        self._styled.add(name)
        label, colour = SERIES_STYLE.get(name, (name, None))
        self._rec.log(f"{ENTITY['stats']}/{name}", self._rr.SeriesLines(
            names=[label], colors=None if colour is None else [colour], widths=[1.5]), static=True)

    def _note_max(self, name: str, values) -> None:
        v = np.asarray(values, dtype=np.float64)
        v = v[np.isfinite(v)]
        if v.size:
            self.maxima[name] = max(self.maxima.get(name, -math.inf), float(v.max()))

    def add(self, i: int, ts: float, name: str, value: float) -> None:
        """One value at frame ``i`` (buffered)."""
        self._style(name)
        self._note_max(name, [value])
        self._buffer.add(f"{ENTITY['stats']}/{name}", "scalar", (i, ts, value))

    def send_whole(self, name: str, frames, values, timestamps=None) -> None:
        """A whole series at once (sent now): ``frames`` (n,) ints, ``values`` (n,), ``timestamps`` (n,) s."""
        rr = self._rr
        f = np.asarray(frames, dtype=np.int64).ravel()
        v = np.asarray(values, dtype=np.float64).ravel()
        if f.shape != v.shape:
            raise ValueError(f"log_series: {f.size} frames but {v.size} values")
        indexes = [rr.TimeColumn("frame", sequence=f)]
        if timestamps is not None:
            t = np.asarray(timestamps, dtype=np.float64).ravel()
            if t.shape != f.shape:
                raise ValueError(f"log_series: {f.size} frames but {t.size} timestamps")
            if self._buffer.time_as_timestamp:
                indexes.append(rr.TimeColumn("time", timestamp=t))
            else:
                indexes.append(rr.TimeColumn("time", duration=t))
        self._style(name)
        self._note_max(name, v)
        self._rec.send_columns(f"{ENTITY['stats']}/{name}", indexes=indexes, columns=rr.Scalars.columns(scalars=v))
