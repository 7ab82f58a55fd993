"""Log axes that read at a glance: ticks labelled as plain numbers (0.01, 0.5, 20), never 5.6×10⁻¹.

Call :func:`readable_log_axis` after plotting: the labels depend on the range shown. Over more
than a decade only the decades are labelled (minor ticks unlabelled); within about a decade the
minor ticks (2, 3 ... 9 times a decade) are labelled too, as there is at most one decade.
"""

import math

from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

#: Below this many decades shown, the minor ticks are labelled as well.
LABEL_MINOR_BELOW_DECADES = 1.5


def plain(value: float, _position=None) -> str:
    """A tick label: the shortest plain form of ``value`` (1e-05 stays as such: narrower than 0.00001)."""
    return f"{value:g}"


def readable_log_axis(ax, axis: str = "y") -> None:
    """Decade ticks with plain labels on ``ax``'s log ``axis`` ("x" or "y")."""
    target = ax.yaxis if axis == "y" else ax.xaxis
    low, high = sorted(ax.get_ylim() if axis == "y" else ax.get_xlim())
    target.set_major_locator(LogLocator(base=10.0, numticks=12))
    target.set_minor_locator(LogLocator(base=10.0, subs=[float(s) for s in range(2, 10)], numticks=12))
    target.set_major_formatter(FuncFormatter(plain))
    narrow = low > 0 and math.log10(high / low) < LABEL_MINOR_BELOW_DECADES
    target.set_minor_formatter(FuncFormatter(plain) if narrow else NullFormatter())
