"""The columns the summary and the figures read, kept in memory with a bounded number of rows.

The CSV streams to disk (``core.recorder``) and keeps nothing; this observer keeps only the
Section V role columns (``scenario.ROLES``), at the CSV's interval while they fit in
:data:`MAX_ROWS` rows, then at twice, four times ... that interval (every other row is
dropped each time the rows fill up): memory stays flat however long the run. A 45 s run at
the default 10 ms interval keeps all its 4 501 rows, so its summary is that of every row.
"""

from array import array
from time import perf_counter

#: Rows kept at most (13 columns of 8 bytes: 5.2 MB; a run of up to 500 s at 10 ms keeps every row).
MAX_ROWS = 50_000


def role_columns(roles: dict) -> list:
    cols: list[str] = []
    for value in roles.values():
        cols.extend(value if isinstance(value, tuple) else (value,))
    return cols


class AnalysisRecorder:
    """Observer keeping ``time`` and the role columns the system has, decimated to :data:`MAX_ROWS`."""

    def __init__(self, names, outputs, every: int, roles: dict, max_rows: int = MAX_ROWS):
        self.every = every
        wanted = set(role_columns(roles))
        self._where = [(i, p, f"{n}.{v}") for i, (n, outs) in enumerate(zip(names, outputs, strict=True))
                       for p, v in enumerate(outs) if f"{n}.{v}" in wanted]
        self.columns = ["time"] + [c for _, _, c in self._where]
        self._data = [array("d") for _ in self.columns]
        self._max_rows = max(2, max_rows)
        self.stride = 1                    # keep every stride-th observation
        self._seen = 0
        self._last: tuple[float, list[float]] | None = None   # the last observation if not kept (the stop time's)
        self.last_time: float | None = None                   # time of the last observation
        self.busy = 0.0

    @property
    def rows(self) -> int:
        return len(self._data[0])

    @property
    def interval_ticks(self) -> int:
        """Ticks between kept rows now."""
        return self.every * self.stride

    def observe(self, k: int, t: float, values) -> None:
        t0 = perf_counter()
        seen, self._seen = self._seen, self._seen + 1
        self.last_time = t
        if seen % self.stride:
            self._last = (t, [values[i][p] for i, p, _ in self._where])
        else:
            self._last = None
            data = self._data
            data[0].append(t)
            for j, (i, p, _) in enumerate(self._where, start=1):
                data[j].append(values[i][p])
            if len(data[0]) >= self._max_rows:
                self._data = [a[::2] for a in data]     # every other row: the interval doubles
                self.stride *= 2
        self.busy += perf_counter() - t0

    def data(self) -> dict:
        """The kept columns as numpy arrays, the last observation always included."""
        import numpy as np
        cols = [np.frombuffer(col, dtype=float) for col in self._data]
        if self._last is not None:
            t, vals = self._last
            cols = [np.append(col, v) for col, v in zip(cols, [t, *vals], strict=True)]
        return {name: np.array(col) for name, col in zip(self.columns, cols, strict=True)}
