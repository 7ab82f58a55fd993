"""How the docs quote a number: three significant digits (the value the tests compare with)."""


def shown(value: float, scale: float = 1.0) -> float:
    """``scale * value`` as the docs write it: three significant digits."""
    return float(f"{scale * value:.3g}")


def cm(value_m: float) -> float:
    """A length in metres as the docs quote it, in cm."""
    return shown(value_m, 100.0)
