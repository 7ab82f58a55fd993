"""The system description as data: components, their step sizes and parameters, connections.

This is what an SSP file describes (``ssp.py`` reads and writes it); the execution
(``execution.py``) runs any :class:`System` without knowing what its components are.
"""

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from math import isfinite
from typing import Any

from .errors import BadSystemError

#: Relative tolerance of "a whole multiple of the step": the decimal step sizes of system
#: files (0.001, 0.01, 0.1) are not exact in binary, so 0.1 / 0.001 is 100.00000000000001.
STEP_RATIO_TOLERANCE = 1e-9
#: A component name: letters, digits, "_" and "-" (no ".", ",", quote, space or "="): it heads the
#: results' columns ("name.variable", comma-separated) and is addressed as "name.parameter=value".
COMPONENT_NAME = re.compile(r"[^\W][\w\-]*")


def whole_steps(duration: float, step: float) -> int | None:
    """``duration`` as a positive whole number of ``step``, or None if it is not one."""
    if not (isfinite(duration) and isfinite(step) and duration > 0 and step > 0):
        return None
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > STEP_RATIO_TOLERANCE * max(duration, step):
        return None
    return n


@dataclass(frozen=True)
class Component:
    """One simulator: a name, what to instantiate (an FMU file or an in-process kind), its step."""

    name: str
    source: str                     # FMU path (or SSP resource) for FMU runs
    kind: str                       # model identifier (the FMU file's stem); selects an in-process model
    step_size: float
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """start_component.start_variable -> end_component.end_variable."""

    start_component: str
    start_variable: str
    end_component: str
    end_variable: str

    def __str__(self) -> str:
        return f"{self.start_component}.{self.start_variable} -> {self.end_component}.{self.end_variable}"


@dataclass(frozen=True)
class System:
    """Components (in the file's order), connections, base step, start and stop time."""

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    base_step: float
    start_time: float = 0.0
    stop_time: float | None = None
    origin: str = "<built-in>"
    #: The connectors the system file declares, {component: {name: (kind, type[, unit])}}: checked
    #: against the FMUs with those of its connections (empty for a system built in code).
    connectors: Mapping[str, Mapping[str, tuple[str, ...]]] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for c in self.components:
            if not COMPONENT_NAME.fullmatch(c.name):
                raise BadSystemError(f"{self.origin}: component name {c.name!r}: expected letters, digits, '_' or "
                                     "'-' (it heads the results' columns as name.variable and is set as "
                                     "name.parameter=value)")

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise BadSystemError(f"{self.origin}: no component named {name!r}")

    def step_factors(self) -> dict[str, int]:
        """Each component's step as an integer number of base steps; raise if not a positive multiple."""
        factors: dict[str, int] = {}
        for c in self.components:
            if not (c.step_size > 0.0):
                raise BadSystemError(f"{self.origin}: component {c.name}: step size {c.step_size!r} s must be > 0")
            n = whole_steps(c.step_size, self.base_step)
            if n is None:
                raise BadSystemError(f"{self.origin}: component {c.name}: step size {c.step_size!r} s is not a "
                                     f"positive integer multiple of the base step {self.base_step!r} s")
            factors[c.name] = n
        return factors

    def with_step_sizes(self, steps: dict[str, float]) -> "System":
        """Copy with ``{component: step size}`` replacing those components' step sizes."""
        unknown = sorted(set(steps) - {c.name for c in self.components})
        if unknown:
            raise BadSystemError(f"{self.origin}: no component named {unknown[0]!r}")
        comps = tuple(replace(c, step_size=float(steps.get(c.name, c.step_size))) for c in self.components)
        return replace(self, components=comps)

    def with_parameters(self, overrides: dict[str, dict[str, Any]]) -> "System":
        """Copy with ``{component: {parameter: value}}`` merged into the components' parameters."""
        unknown = sorted(set(overrides) - {c.name for c in self.components})
        if unknown:
            raise BadSystemError(f"{self.origin}: no component named {unknown[0]!r} "
                                 f"(components: {', '.join(c.name for c in self.components)})")
        comps = tuple(replace(c, parameters={**c.parameters, **overrides.get(c.name, {})}) for c in self.components)
        return replace(self, components=comps)
