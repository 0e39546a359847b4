"""Experiences, history and macro generation (paper section III-B-3, eqs. 9-16)."""

from __future__ import annotations

import random
from dataclasses import dataclass

from lcrs_agent.config import LCRSConfig
from lcrs_agent.macro import Macro, MacroSet


@dataclass(slots=True)
class Experience:
    """E_u = (m_u, k_u, R_u) of eq. (9), plus whether the episode ended with it."""

    macro: Macro
    k: int
    """Unit time steps of the application."""
    ret: float
    """R_u: the discounted reward of the application, sum_k gamma^(k-1) r_(t+k)."""
    terminal: bool = False


@dataclass(slots=True)
class PairEstimate:
    """Eqs. (11)-(13) for one consecutive pair (m1, m2) of the history."""

    m1: Macro
    m2: Macro
    n: int
    """sum_j n(j): how often m2 followed m1."""
    q3: float
    """Q(m3) by eq. (11)."""


def estimate_pairs(history: list[Experience], gamma: float) -> dict[tuple[int, int], PairEstimate]:
    """Q(m3) of eq. (11) for every consecutive pair (m_j, m_(j+1)) of the history.

    Sigma(f(j)) of eq. (12) is the mean of f over the j with n(j) = 1 (eq. 13),
    0 <= j < N - 2 so that E_(j+2) exists. Pairs never span two episodes; a
    pair whose second experience ended its episode has Q(m_(j+2)) = 0.
    """
    sums: dict[tuple[int, int], list] = {}
    last = len(history)
    for j in range(last - 1):
        e, f = history[j], history[j + 1]
        if e.terminal:
            continue
        if f.terminal:
            q_next = 0.0
        elif j + 2 < last:
            q_next = history[j + 2].macro.q
        else:
            continue
        key = (e.macro.id, f.macro.id)
        acc = sums.get(key)
        if acc is None:
            acc = sums[key] = [e.macro, f.macro, 0, 0.0, 0.0, 0.0, 0.0, 0.0]
        acc[2] += 1
        acc[3] += e.ret  # R_j
        acc[4] += f.ret  # R_(j+1)
        acc[5] += e.k  # k_j
        acc[6] += e.k + f.k  # k_j + k_(j+1)
        acc[7] += q_next  # Q(m_(j+2))
    out = {}
    for key, (m1, m2, n, r1, r2, k1, k12, qn) in sums.items():
        q3 = r1 / n + gamma ** (k1 / n) * (r2 / n) + gamma ** (k12 / n) * (qn / n)  # eq. (11)
        out[key] = PairEstimate(m1, m2, n, q3)
    return out


def generate(macros: MacroSet, history: list[Experience], cfg: LCRSConfig, rng: random.Random) -> str | None:
    """One round of generation (Steps 1-3). Returns the outcome, or None if no pair qualified.

    Step 1 draws an experience at random and pairs it with its successor (only
    consecutive pairs give eq. 12 a non-empty sum); "otherwise return to step
    1" is bounded by trying each distinct pair at most once, in the random
    order of the draws. A pair whose combination or new macro is not kept
    (longer than L_max, cyclic, duplicate) counts as not qualifying.
    """
    estimates = estimate_pairs(history, cfg.gamma)
    if not estimates:
        return None
    order = list(range(len(history) - 1))
    rng.shuffle(order)
    tried: set[tuple[int, int]] = set()
    for j in order:
        key = (history[j].macro.id, history[j + 1].macro.id)
        est = estimates.get(key)
        if est is None or key in tried:
            continue
        tried.add(key)
        m1, m2 = est.m1, est.m2
        if m2.state == m1.state:
            continue  # Step 3 of application repeats m1 before any child could be reached
        # Conditions (14) and (15): m3 must beat both parts by a margin.
        if est.q3 > cfg.beta1 * m1.q + cfg.c1 and est.q3 > cfg.beta2 * m2.q + cfg.c2:
            outcome = macros.combine_or_add(m1, m2, est.q3)  # Step 3, condition (16)
            if not outcome.startswith("rejected"):
                return outcome
    return None
