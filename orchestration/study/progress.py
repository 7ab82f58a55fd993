"""Progress of a long command on stderr: what it does, how far it is, and the time left.

On a terminal a bar (tqdm) that the command updates; elsewhere (a log, a CI job) nothing, or with
``verbose`` a line every :data:`LINE_INTERVAL_S`. Quiet (``-q``) shows nothing at all.
"""

import sys
import time
from typing import Any

#: Seconds between two progress lines when stderr is not a terminal (``-v``).
LINE_INTERVAL_S = 5.0


class Progress:
    """One progress display (see the module docstring); ``unit`` of what it counts ("s" simulated,
    "run")."""

    def __init__(self, enabled: bool = True, verbose: bool = False, unit: str = "s", desc: str = ""):
        self.unit, self.desc = unit, desc
        self.enabled = enabled and (verbose or sys.stderr.isatty())
        self.lines = enabled and verbose and not sys.stderr.isatty()
        self._bar: Any = None              # a tqdm bar, once one is drawn
        self._last = 0.0
        self._t0 = time.monotonic()

    def stage(self, text: str) -> None:
        """Say what the command does now (before the counting starts: loading, building ...)."""
        self.desc = text
        if self._bar is not None:
            self._bar.set_description_str(text)
        elif self.lines:
            self._line(f"{text} ...", force=True)
        elif self.enabled:                        # a terminal: one line, overwritten by the bar
            sys.stderr.write(f"\rtriwheel: {text} ...\x1b[K")
            sys.stderr.flush()

    def update(self, done: float, total: float) -> None:
        if not self.enabled:
            return
        if self.lines:
            rate = done / max(time.monotonic() - self._t0, 1e-9)
            left = (total - done) / rate if rate > 0 else float("inf")
            self._line(f"{self.desc}: {done:.6g} of {total:.6g} {self.unit}, about {left:.0f} s left",
                       force=done >= total)
            return
        if self._bar is None:
            from tqdm import tqdm
            self._bar = tqdm(total=total, unit=self.unit, desc=self.desc, leave=False, file=sys.stderr,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} "
                                        "[{elapsed}<{remaining}]")
        self._bar.n = done
        self._bar.refresh()

    def _line(self, text: str, force: bool = False) -> None:
        now = time.monotonic()
        if self.lines and (force or now - self._last >= LINE_INTERVAL_S):
            self._last = now
            print(f"triwheel: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and not self.lines:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()


#: A progress that shows nothing.
SILENT = Progress(enabled=False)
