"""Time on an integer grid: is a duration a whole number of steps?"""

from math import isfinite

#: Relative tolerance of "a whole multiple of the step": the decimal step sizes of system
#: files (0.001, 0.01, 0.1) are not exact in binary, so 0.1 / 0.001 is 100.00000000000001.
STEP_RATIO_TOLERANCE = 1e-9


def whole_steps(duration: float, step: float) -> int | None:
    """``duration`` as a positive whole number of ``step``, or None if it is not one."""
    if not (isfinite(duration) and isfinite(step) and duration > 0 and step > 0):
        return None
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > STEP_RATIO_TOLERANCE * max(duration, step):
        return None
    return n
