"""Macro actions m = ((s, a), M) (eq. 4) and the repository M(s) they are selected from."""

from __future__ import annotations

from collections.abc import Callable, Iterator


class Macro:
    """A macro action: the rule (state, action) and children M, indexed by their state.

    Step 4 of application needs "the child whose state part equals s'" (the
    paper says action part; docs/paper-notes.md), and a macro holds at most one child per
    state, so ``children`` maps state -> child: the lookup is O(1). Children
    are shared references, not copies: one macro can be the child of many.
    """

    __slots__ = ("id", "state", "action", "q", "children", "parents", "length")

    def __init__(self, id: int, state: int, action: int, q: float) -> None:
        self.id = id
        self.state = state
        self.action = action
        self.q = q
        self.children: dict[int, Macro] = {}
        self.parents: list[Macro] = []
        self.length = 1  # eq. (7); kept up to date by MacroSet

    def __repr__(self) -> str:
        kids = ",".join(f"m{c.id}" for c in self.children.values())
        return f"Macro(m{self.id}, s={self.state}, a={self.action}, q={self.q:.3f}, |m|={self.length}, M={{{kids}}})"


def macro_lengths(macros: list[Macro]) -> dict[int, float]:
    """The length of every macro by eq. (7), computed afresh (memoised DFS).

    A macro that reaches itself has no finite length: it and every macro that
    reaches it get ``inf``.
    """
    length: dict[int, float] = {}
    on_path: set[int] = set()

    def visit(m: Macro) -> float:
        if m.id in length:
            return length[m.id]
        if m.id in on_path:
            return float("inf")
        on_path.add(m.id)
        best = 0.0
        for c in m.children.values():
            best = max(best, visit(c))
        on_path.discard(m.id)
        length[m.id] = 1 + best
        return length[m.id]

    for m in macros:
        visit(m)
    return length


class MacroSet:
    """All macros, grouped by state part: ``candidates(s)`` is M(s) of eq. (8).

    Step 0: one length-1 macro per (state, action). Generation (Step 3) either
    combines m2 into m1 or adds m3 = ((s1, a1), {m2}) to M(s1); anything that
    would be longer than ``max_length`` (L_max), or cyclic, is not kept. With
    ``copy_primitives`` a Step-0 m1 is never combined into: the combination
    is added to M(s1) as m3 instead (the ``lcrs_copycombine`` variant).
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        max_length: int,
        initial_q: float = 0.0,
        max_per_state: int | None = None,
        copy_primitives: bool = False,
    ) -> None:
        self.n_states = n_states
        self.n_actions = n_actions
        self.max_length = max_length
        self.max_per_state = max_per_state
        self.copy_primitives = copy_primitives
        self.macros: list[Macro] = []
        self.by_state: list[list[Macro]] = [[] for _ in range(n_states)]
        for s in range(n_states):
            for a in range(n_actions):
                self._new(s, a, initial_q)

    def _new(self, state: int, action: int, q: float) -> Macro:
        m = Macro(len(self.macros), state, action, q)
        self.macros.append(m)
        self.by_state[state].append(m)
        return m

    def candidates(self, state: int) -> list[Macro]:
        return self.by_state[state]

    def primitive(self, state: int, action: int) -> Macro:
        """The Step 0 macro ((state, action), {})."""
        return self.macros[state * self.n_actions + action]

    def is_primitive(self, m: Macro) -> bool:
        """Whether ``m`` is a Step 0 macro (made first, ids 0 .. states x actions - 1)."""
        return m.id < self.n_states * self.n_actions

    def __len__(self) -> int:
        return len(self.macros)

    def __iter__(self) -> Iterator[Macro]:
        return iter(self.macros)

    @property
    def longest(self) -> int:
        return max(m.length for m in self.macros)

    @staticmethod
    def reaches(src: Macro, dst: Macro) -> bool:
        """Whether ``dst`` is ``src`` or one of its descendants."""
        stack, seen = [src], set()
        while stack:
            m = stack.pop()
            if m is dst:
                return True
            if m.id not in seen:
                seen.add(m.id)
                stack.extend(m.children.values())
        return False

    def _grown_lengths(self, m1: Macro, new_len: int) -> dict[int, int] | None:
        """Lengths of m1 and its ancestors if |m1| became ``new_len``; None if one exceeds L_max."""
        changed = {m1.id: new_len}
        frontier = [m1]
        while frontier:
            child = frontier.pop()
            for p in child.parents:
                cand = changed[child.id] + 1
                if cand > changed.get(p.id, p.length):
                    if cand > self.max_length:
                        return None
                    changed[p.id] = cand
                    frontier.append(p)
        return changed

    def combine_or_add(self, m1: Macro, m2: Macro, q3: float) -> str:
        """Step 3 of generation. Returns 'combined', 'added', or 'rejected: <why>'."""
        s2 = m2.state
        keep_rule = self.copy_primitives and self.is_primitive(m1)  # the variant: add the combination as m3
        if s2 not in m1.children and not keep_rule:  # condition (16): no child of m1 has state s2
            if self.reaches(m2, m1):
                return "rejected: cycle"  # m1 would reach itself: |m1| infinite (eq. 7)
            new_len = max(m1.length, m2.length + 1)
            if new_len > self.max_length:
                return "rejected: longer than L_max"
            changed = self._grown_lengths(m1, new_len)
            if changed is None:
                return "rejected: an ancestor longer than L_max"
            m1.children[s2] = m2
            m2.parents.append(m1)
            for mid, length in changed.items():
                self.macros[mid].length = length
            return "combined"
        # (16) fails: m1 already has a child of state s2 (possibly m2 itself). The paper adds
        # m3 = ((s1, a1), {m2}) to M(s1); only an exact copy of an existing macro is refused. (With
        # copy_primitives a Step-0 m1 comes here too: m3 is the combination, m1 stays childless.)
        if m2.length + 1 > self.max_length:
            return "rejected: longer than L_max"
        if self.max_per_state is not None and len(self.by_state[m1.state]) >= self.max_per_state:
            return "rejected: M(s1) is full"
        for m in self.by_state[m1.state]:
            if m.action == m1.action and len(m.children) == 1 and m.children.get(s2) is m2:
                return "rejected: duplicate"
        m3 = self._new(m1.state, m1.action, q3)
        m3.children[s2] = m2
        m2.parents.append(m3)
        m3.length = m2.length + 1
        return "added"

    # ------------------------------------------------------------ inspection
    def describe(
        self,
        state: int,
        state_name: Callable[[int], str] = str,
        action_name: Callable[[int], str] = str,
    ) -> list[str]:
        """One line per macro of M(state): id, action, Q, length, children."""
        lines = []
        for m in sorted(self.by_state[state], key=lambda m: -m.q):
            kids = ", ".join(f"m{c.id}" for c in m.children.values()) or "-"
            lines.append(f"m{m.id}: a={action_name(m.action)} Q={m.q:+.3f} |m|={m.length} children: {kids}")
        return [f"M({state_name(state)}):"] + ["  " + x for x in lines]

    def tree(
        self,
        m: Macro,
        state_name: Callable[[int], str] = str,
        action_name: Callable[[int], str] = str,
    ) -> str:
        """The macro as an indented tree, like the paper's Fig. 2; shared subtrees are marked."""
        out: list[str] = []
        shown: set[int] = set()

        def walk(node: Macro, prefix: str, last: bool, root: bool) -> None:
            head = "" if root else ("└── " if last else "├── ")
            again = node.id in shown and node.children
            label = f"m{node.id} [{state_name(node.state)}] -> {action_name(node.action)}"
            extra = f"  Q={node.q:+.3f} |m|={node.length}" if root else ""
            out.append(prefix + head + label + extra + ("  (shared, shown above)" if again else ""))
            if again:
                return
            shown.add(node.id)
            kids = list(node.children.values())
            for i, c in enumerate(kids):
                walk(c, prefix + ("" if root else ("    " if last else "│   ")), i == len(kids) - 1, False)

        walk(m, "", True, True)
        return "\n".join(out)
