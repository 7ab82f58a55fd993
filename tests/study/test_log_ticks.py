"""Log axes label their ticks as plain numbers, the minor ones too when less than ~a decade shows."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from triwheel.study.log_ticks import readable_log_axis  # noqa: E402


def _labels(low, high):
    """(major, minor) labels of the ticks inside [low, high]."""
    fig, ax = plt.subplots()
    ax.semilogy([0, 1], [low, high])
    ax.set_ylim(low, high)
    readable_log_axis(ax)
    fig.canvas.draw()
    out = []
    for minor in (False, True):
        ticks = ax.yaxis.get_minor_ticks() if minor else ax.yaxis.get_major_ticks()
        out.append([t.label1.get_text() for t in ticks if low <= t.get_loc() <= high and t.label1.get_text()])
    plt.close(fig)
    return out


def test_several_decades_label_the_decades_only():
    major, minor = _labels(1e-4, 20.0)
    assert major == ["0.0001", "0.001", "0.01", "0.1", "1", "10"] and minor == []


@pytest.mark.parametrize("low, high, expected", [(7.5, 12.0, ["8", "9", "20"]), (0.3, 0.8, ["0.3", "0.4", "0.5",
                                                                                            "0.6", "0.7", "0.8"])])
def test_within_a_decade_the_minor_ticks_are_labelled_plainly(low, high, expected):
    major, minor = _labels(low, high)
    assert set(expected) - {"20"} <= set(minor) and not any("times" in t or "^" in t for t in major + minor)
