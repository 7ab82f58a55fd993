"""Numbers as text, one way everywhere: tables, summaries, claims and messages."""

import math

#: What a missing number (never reached, a failed run, a diverged value) is shown as.
MISSING = "n/a"


def number(value, digits: int = 4, unit: str = "", scale: float = 1.0) -> str:
    """``value`` (times ``scale``) with ``digits`` significant digits and its unit, ``n/a`` for
    None or NaN, ``inf`` for an infinity; booleans and text as they are."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    value = value * scale
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    text = f"{value:.{digits}g}" if isinstance(value, float) else str(value)
    return f"{text} {unit}" if unit else text


def cm(value_m, digits: int = 3) -> str:
    """A length given in metres, shown in centimetres."""
    return number(value_m, digits, "cm", 100.0)


def length(value_m, digits: int = 3) -> str:
    """A length given in metres: in centimetres below 1 m, in metres from 1 m on."""
    if isinstance(value_m, (int, float)) and not isinstance(value_m, bool) and math.isfinite(value_m) \
            and abs(value_m) >= 1.0:
        return number(value_m, digits, "m")
    return cm(value_m, digits)
