"""Observers of a run: a CSV recorder that writes as the run goes (and keeps the columns for analysis)."""

from pathlib import Path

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

    def observe(self, k: int, t: float, values) -> None:
        if k % self.every == 0:
            row = [t]
            for vals in values:
                row.extend(vals)
            self.rows.append(row)
            self._file.write(",".join([repr(float(v)) for v in row]) + "\n")
        if k % self._flush_every == 0:
            self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def data(self) -> dict:
        """The recorded columns as numpy arrays keyed by column name."""
        import numpy as np
        table = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.columns))
        return {name: table[:, j] for j, name in enumerate(self.columns)}
