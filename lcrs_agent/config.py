"""Validated, frozen configuration of the LCRS agent (defaults: the paper's Table II)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from sweep_env.config import check_int, check_real


@dataclass(frozen=True)
class LCRSConfig:
    """Learning parameters. Table II gives alpha, gamma, tau, N, L_max, C1, C2, beta1, beta2.

    The rest are choices the paper leaves open (docs/paper-notes.md).

    The defaults assume the paper's dense rewards in [-1, 1] (eq. 3): with gamma = 0.9 returns span about
    -10 to +10, ``tau`` = 0.5 separates actions a few return units apart, and ``c1`` = ``c2`` = 4 ask a new
    macro to beat its parts by 4 return units. For other rewards choose ``tau`` about a tenth to a fifth of
    the return difference between a good and a bad action in one state (FrozenLake's 0/1 goal reward needs
    0.1, examples/other_envs.py), and scale ``c1``, ``c2`` the same way, or no macro is ever generated.
    """

    alpha: float = 0.1
    """Learning rate of eq. (19), in [0, 1]."""
    gamma: float = 0.9
    """Discount rate of eqs. (11), (18), (19), in [0, 1]."""
    tau: float = 0.5
    """Softmax temperature of eq. (8), > 0."""
    history_size: int = 100
    """N of eq. (10): experiences kept; generation runs every N macro time steps."""
    max_length: int = 8
    """L_max: combined or generated macros longer than this are not kept."""
    c1: float = 4.0
    c2: float = 4.0
    beta1: float = 1.0
    beta2: float = 1.0
    macros: bool = True
    """Generate macros (LCRS, sarsa_m). False keeps the primitive rules only (sarsa_s, sarsa)."""
    max_repeats: int = 2
    """Step 3 bound: a rule applied this many extra times with no change of state ends its macro."""
    initial_q: float = 0.0
    """Q of the Step 0 macros."""
    max_macros_per_state: int | None = None
    """Cap on the size of M(s): a new m3 for a full M(s) is not kept (combinations still are). None: no cap,
    as in the paper, where the macro count keeps growing (benchmarks/train_speed.py)."""
    copy_primitives: bool = False
    """Step 3 of generation never combines into a Step-0 macro: where the paper sets m1 <- ((s1, a1), M1 u {m2})
    for a length-1 m1, add that macro to M(s1) as a new one and leave the primitive rule childless (the
    ``lcrs_copycombine`` variant; docs/lcrs.md, "The trap"). False: the paper's in-place combination."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "alpha", check_real("alpha", self.alpha, 0.0, 1.0))
        set_(self, "gamma", check_real("gamma", self.gamma, 0.0, 1.0))
        set_(self, "tau", check_real("tau", self.tau, 0.0, 1e6, lo_open=True))
        set_(self, "history_size", check_int("history_size", self.history_size, 3, 1_000_000))
        set_(self, "max_length", check_int("max_length", self.max_length, 1, 1000))
        for name in ("c1", "c2", "beta1", "beta2"):  # the paper: all > 0
            set_(self, name, check_real(name, getattr(self, name), 0.0, 1e6, lo_open=True))
        if not isinstance(self.macros, bool):
            raise ValueError(f"macros must be True or False, got {self.macros!r}")
        set_(self, "max_repeats", check_int("max_repeats", self.max_repeats, 0, 1_000_000))
        set_(self, "initial_q", check_real("initial_q", self.initial_q, -1e6, 1e6))
        if not isinstance(self.copy_primitives, bool):
            raise ValueError(f"copy_primitives must be True or False, got {self.copy_primitives!r}")
        if self.max_macros_per_state is not None:
            cap = check_int("max_macros_per_state", self.max_macros_per_state, 1, 1_000_000)
            set_(self, "max_macros_per_state", cap)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


LCRS_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(LCRSConfig))
"""Every LCRSConfig field: the keys ``--agent-arg`` takes."""
