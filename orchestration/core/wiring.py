"""The connections of a system resolved against its slaves: which value moves from where to where.

Positions, not names, are what moves at run time: each end slave's bound inputs are grouped by
the slave they come from (the values of one start slave move together), and a group knows the
positions of its values among the start slave's outputs.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

from .errors import BadSystemError
from .slave import depends_on_inputs
from .system import System

#: Picks the values of one group from a slave's outputs.
Picker = Callable[[Sequence[float]], tuple[float, ...]]


def picker(positions: Sequence[int]) -> Picker:
    """A function returning the items at ``positions`` of a sequence, as a tuple (in C: itemgetter)."""
    if len(positions) == 1:
        (p,) = positions
        return lambda values: (values[p],)
    many: Picker = itemgetter(*positions)
    return many


@dataclass(frozen=True)
class Group:
    """Inputs of one end slave fed by one start slave: the source, how to pick its values, where they go."""

    source: int
    pick: Picker              # outputs of the source -> the values of this group
    positions: tuple[int, ...]  # positions of these values among the end slave's bound inputs


class Wiring:
    """Slaves (in system order) and their connections, checked and resolved to positions.

    Every output of every slave is bound (observers may record any of them); each slave's
    inputs are bound in the order of the groups that feed them.
    """

    def __init__(self, system: System, slaves: Mapping[str, Any]):
        self.names = [c.name for c in system.components]
        missing = [n for n in self.names if n not in slaves]
        if missing:
            raise BadSystemError(f"{system.origin}: no slave for component {missing[0]!r}")
        self.slaves = [slaves[n] for n in self.names]
        index = {n: i for i, n in enumerate(self.names)}
        self.outputs = [list(s.output_names) for s in self.slaves]
        # per end slave: (start slave, output position, input)
        links: list[list[tuple[int, int, str]]] = [[] for _ in self.slaves]
        fed: dict[tuple[str, str], Any] = {}
        for conn in system.connections:
            for comp, var, known, what in ((conn.start_component, conn.start_variable, "output_names", "output"),
                                           (conn.end_component, conn.end_variable, "input_names", "input")):
                if comp not in index:
                    raise BadSystemError(f"{system.origin}: connection {conn}: no component {comp!r}")
                if var not in getattr(self.slaves[index[comp]], known):
                    raise BadSystemError(f"{system.origin}: connection {conn}: {comp} has no {what} {var!r}")
            key = (conn.end_component, conn.end_variable)
            if key in fed:
                raise BadSystemError(f"{system.origin}: input {key[0]}.{key[1]} is fed twice: by {fed[key]} and {conn}")
            fed[key] = conn
            s, e = index[conn.start_component], index[conn.end_component]
            links[e].append((s, self.outputs[s].index(conn.start_variable), conn.end_variable))
        links = [sorted(ln, key=lambda x: x[0]) for ln in links]
        #: per end slave: the (start slave, output position) of each bound input
        self.transfers = [[(s, p) for s, p, _ in ln] for ln in links]
        #: per end slave: its input groups, one per start slave
        self.groups = []
        for e, ln in enumerate(links):
            self.slaves[e].bind([name for _, _, name in ln], self.outputs[e])
            groups = []
            for s in sorted({s for s, _, _ in ln}):
                positions = tuple(j for j, (src, _, _) in enumerate(ln) if src == s)
                groups.append(Group(s, picker([ln[j][1] for j in positions]), positions))
            self.groups.append(tuple(groups))
        n = len(self.slaves)
        #: per slave: positions of its outputs that feed an input (checked for NaN / inf when read)
        self.connected = [tuple(sorted({p for tr in self.transfers for s, p in tr if s == i})) for i in range(n)]
        #: per slave: the slaves it feeds
        self.consumers = [sorted({e for e in range(n) for s, _ in self.transfers[e] if s == i}) for i in range(n)]
        #: per slave: the slaves it exchanges values with, either way
        self.neighbours: list[set[int]] = [set() for _ in range(n)]
        for e, tr in enumerate(self.transfers):
            for s, _ in tr:
                self.neighbours[e].add(s)
                self.neighbours[s].add(e)
        #: per slave: its outputs change when its inputs are set (it has inputs, and some output
        #: depends on them directly)
        self.feedthrough = [bool(self.transfers[i]) and depends_on_inputs(self.slaves[i], self.outputs[i])
                            for i in range(n)]
