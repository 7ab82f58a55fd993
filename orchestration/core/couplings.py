"""Co-simulation algorithms: who is fed in which order at a tick, and which values are read when.

Time is an integer tick k (t_k = t_0 + k h). A slave communicates every ``comm[i]`` ticks; a
group of values moves at tick k when both its ends communicate there. A coupling turns that
into a :class:`TickPlan` per tick, named data that the execution carries out:

``sampled``: the due slaves are visited in dependency order (a slave whose outputs depend
directly on its inputs comes before the slaves it feeds); each is fed the latest published
values, those of slaves visited before it at this instant included, so a direct-feedthrough
sampled controller acts with no added delay. An algebraic loop (a cycle of such slaves) has no
such order and is refused.

``jacobi``: every due slave is fed the values published at the end of the others' previous
steps (libcosim's fixed-step algorithm): one step of delay per direct-feedthrough slave.
"""

import itertools
from typing import TYPE_CHECKING, NamedTuple, NoReturn

from .errors import BadSystemError
from .slave import depends_on_inputs

if TYPE_CHECKING:
    from .wiring import Picker, Wiring


class Feed(NamedTuple):
    """Feeding one slave at a tick: the groups whose values move, and how they are set.

    ``setter`` is "all" (set_inputs with every bound input), "some" (set_some_inputs with the
    inputs at ``positions``) or None (nothing moved, and the slave keeps its inputs: no call).
    ``sent`` are the groups whose held values are sent, in order; ``alone`` the one group when
    only one is sent. A named tuple: the execution's loop unpacks it as it is.
    """

    slave: int
    moves: tuple[tuple[int, int, "Picker"], ...]   # (group index, source slave, picker) of the moving groups
    setter: str | None
    positions: tuple[int, ...] | None
    sent: tuple[int, ...]
    alone: int | None


class TickPlan(NamedTuple):
    """What one tick does: read ``read_first`` (end-of-step values), then the feeds in order,
    then the ``due`` slaves step (in that order)."""

    due: tuple[int, ...]
    read_first: tuple[int, ...]
    feeds: tuple[Feed, ...]


class Coupling:
    """Base of the algorithms: the visiting order and when a slave's outputs must be read again."""

    name = ""

    def __init__(self, wiring: "Wiring"):
        self.wiring = wiring
        n = len(wiring.slaves)
        self.order = self.visiting_order()
        rank = {i: r for r, i in enumerate(self.order)}
        #: per slave: read its outputs again after its inputs are set (before passing them on)
        self.refresh_after_feed = tuple(self.refreshes_after_feed(i) for i in range(n))
        #: per slave: read its outputs again after it steps
        self.refresh_after_step = tuple(self.refreshes_after_step(i, rank) for i in range(n))

    def visiting_order(self) -> tuple[int, ...]:
        return tuple(range(len(self.wiring.slaves)))

    def refreshes_after_feed(self, i: int) -> bool:
        return False

    def refreshes_after_step(self, i: int, rank: dict[int, int]) -> bool:
        return True

    def reads_first(self) -> bool:
        """True if every moving value is read before any input is set at a tick."""
        return False

    # -- plans ----------------------------------------------------------------------
    def feed(self, i: int, k: int, comm: list[int], initial: bool = False) -> Feed:
        """Feeding slave i at tick k (``initial``: the exchange before the first tick, every group)."""
        groups = self.wiring.groups[i]
        moves = tuple((g, grp.source, grp.pick) for g, grp in enumerate(groups)
                      if initial or k % comm[grp.source] == 0)
        partial = self.wiring.slaves[i].capabilities.partial_inputs
        if not groups or (partial and not moves):
            # (a slave that keeps no inputs is set at each of its communication points)
            return Feed(i, moves, None, None, (), None)
        positions: tuple[int, ...] | None
        if len(moves) == len(groups) or not partial:
            setter, positions, sent = "all", None, tuple(range(len(groups)))
        else:
            setter, sent = "some", tuple(g for g, _, _ in moves)
            positions = tuple(itertools.chain.from_iterable(groups[g].positions for g in sent))
        return Feed(i, moves, setter, positions, sent, sent[0] if len(sent) == 1 else None)

    def plan(self, k: int, comm: list[int]) -> TickPlan:
        """The plan of tick k; the same at every tick of the same phase of lcm(comm)."""
        due = tuple(i for i in self.order if k % comm[i] == 0)
        feeds = tuple(self.feed(i, k, comm) for i in due)
        first: tuple[int, ...] = ()
        if self.reads_first():
            first = tuple(dict.fromkeys(src for f in feeds for _, src, _ in f.moves))
        return TickPlan(due, first, feeds)

    def initial_plan(self, comm: list[int]) -> TickPlan:
        """Every input set once before the first tick, in visiting order."""
        return TickPlan(self.order, (), tuple(self.feed(i, 0, comm, initial=True) for i in self.order))


class Sampled(Coupling):
    """The zero-delay sampled-data loop (module docstring)."""

    name = "sampled"

    def visiting_order(self) -> tuple[int, ...]:
        w = self.wiring
        n = len(w.slaves)
        # s before e when e takes outputs of s that depend directly on the inputs of s
        before: dict[int, set[int]] = {e: set() for e in range(n)}
        for e, transfers in enumerate(w.transfers):
            for s in {s for s, _ in transfers}:
                sent = [w.outputs[s][p] for src, p in transfers if src == s]
                if s != e and w.transfers[s] and depends_on_inputs(w.slaves[s], sent):
                    before[e].add(s)
                elif s == e and depends_on_inputs(w.slaves[s], sent):
                    self._loop([s])
        order: list[int] = []
        placed: set[int] = set()
        while len(order) < n:                      # Kahn's algorithm, ties in system order
            ready = [i for i in range(n) if i not in placed and before[i] <= placed]
            if not ready:
                self._loop(self._cycle(before, placed))
            order.append(ready[0])
            placed.add(ready[0])
        return tuple(order)

    def _cycle(self, before: dict[int, set[int]], placed: set[int]) -> list[int]:
        """One cycle among the slaves not placed (each waits for another that waits ...)."""
        start = min(i for i in before if i not in placed)
        path: list[int] = []
        i = start
        while i not in path:
            path.append(i)
            i = min(j for j in before[i] if j not in placed)
        return path[path.index(i):]

    def _loop(self, cycle: list[int]) -> NoReturn:
        names = [self.wiring.names[i] for i in cycle]
        raise BadSystemError("algebraic loop: " + " -> ".join(names + names[:1]) + " (each one's outputs depend "
                             "directly on its inputs): the sampled coupling has no order for it; break it with a "
                             "slave whose outputs do not depend on its inputs, or use the jacobi coupling")

    def refreshes_after_feed(self, i: int) -> bool:
        return self.wiring.feedthrough[i]

    def refreshes_after_step(self, i: int, rank: dict[int, int]) -> bool:
        # a feedthrough slave's end-of-step outputs matter only to consumers visited before it;
        # otherwise the values published at its communication point stay (what observers see)
        return not self.wiring.feedthrough[i] or any(rank[e] < rank[i] for e in self.wiring.consumers[i])


class Jacobi(Coupling):
    """libcosim's fixed-step algorithm (module docstring)."""

    name = "jacobi"

    def reads_first(self) -> bool:
        return True


COUPLINGS = {c.name: c for c in (Sampled, Jacobi)}
