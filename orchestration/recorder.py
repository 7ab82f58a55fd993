"""Observers of a run: a CSV recorder that writes as the run goes (and keeps the columns for analysis)."""

from pathlib import Path
from time import perf_counter

#: Results are flushed to disk at least this often, in simulated seconds.
FLUSH_INTERVAL_S = 1.0


class CsvRecorder:
    """Writes ``time, component.variable, ...`` every ``every`` ticks; floats as shortest round-trip repr."""

    def __init__(self, path: Path, names, outputs, every: int, base_step: float):
        self.path = Path(path)
        self.every = every
        self.columns = ["time"] + [f"{n}.{v}" for n, outs in zip(names, outputs) for v in outs]
        self.rows = []
        self._file = self.path.open("w", newline="\n")
        self._file.write(",".join(self.columns) + "\n")
        self._flush_every = max(1, round(FLUSH_INTERVAL_S / base_step))
        self._flushed = 0
        self.busy = 0.0                                   # seconds spent recording (an observer's cost)
        self._last = [None] * len(outputs)                # per slave: the values list last written ...
        self._text = [""] * len(outputs)                  # ... and its formatted text

    def observe(self, k: int, t: float, values) -> None:
        t0 = perf_counter()
        row, parts = [t], [repr(float(t))]
        for j, vals in enumerate(values):
            row.extend(vals)
            if vals is not self._last[j]:                 # a slave's values are re-read only when they change
                if any(type(v) is not float for v in vals):   # numpy scalars would print as np.float64(...)
                    vals = [float(v) for v in vals]
                # str() of a list of floats is their shortest round-trip repr, in one C call
                self._text[j], self._last[j] = str(vals)[1:-1].replace(", ", ","), values[j]
            if self._text[j]:
                parts.append(self._text[j])
        self.rows.append(row)
        self._file.write(",".join(parts) + "\n")
        if k - self._flushed >= self._flush_every:
            self._file.flush()
            self._flushed = k
        self.busy += perf_counter() - t0

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def data(self) -> dict:
        """The recorded columns as numpy arrays keyed by column name."""
        import numpy as np
        table = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.columns))
        return {name: table[:, j] for j, name in enumerate(self.columns)}
