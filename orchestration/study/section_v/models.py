"""The components as in-process models: which kinds exist, their parameters, and their slaves.

The one place where the study meets ``components.configure``: a component of a system whose
kind (its FMU's model identifier) is one of the components' runs in process through its
builder, wrapped as a core :class:`~triwheel.core.block_slave.BlockSlave`; and the parameters of
such a component are checked from their declarations before anything runs.
"""

import warnings

from ...components.configure import BUILDERS, PARAMETERS, check, defaults
from ...components.errors import TriwheelError
from ...core.block_slave import BlockSlave
from ...core.errors import BadSystemError
from ...core.values import type_name

__all__ = ["KINDS", "check_parameters", "defaults", "in_process_slave", "parameter_types"]

#: The component kinds that have an in-process model.
KINDS = tuple(BUILDERS)


def parameter_types(kind: str) -> dict:
    """{parameter: type name ('Real', 'Integer', 'Boolean', 'String')} of a kind; {} if unknown."""
    return {s.name: type_name(s.type) for s in PARAMETERS.get(kind, ())}


def check_parameters(system) -> None:
    """Check the parameters of every component triwheel knows from their declarations (types,
    domains, a rule file read): a bad value is a BadSystemError now, before any FMU loads (an FMU
    would refuse it too, but only at initialisation)."""
    for c in system.components:
        if c.kind in BUILDERS:
            try:
                with warnings.catch_warnings():        # an extreme value's numpy warnings: the error says it
                    warnings.simplefilter("ignore", RuntimeWarning)
                    check(c.kind, dict(c.parameters))
            except TriwheelError as exc:
                text = str(exc)                         # the component's own message names its kind
                text = text[len(c.kind) + 2:] if text.startswith(f"{c.kind}: ") else text
                raise BadSystemError(f"{system.origin}: component {c.name}: {text}") from None
            except (ArithmeticError, ValueError) as exc:    # a value the component did not check (numpy)
                raise BadSystemError(f"{system.origin}: component {c.name}: its parameters cannot be used "
                                     f"({type(exc).__name__}: {exc})") from None


def in_process_slave(component) -> BlockSlave:
    """The component's model run in process, as a slave."""
    if component.kind not in BUILDERS:
        raise BadSystemError(f"component {component.name}: no in-process model {component.kind!r} "
                             f"(known: {', '.join(BUILDERS)})")
    return BlockSlave(component.name, BUILDERS[component.kind](dict(component.parameters)))
