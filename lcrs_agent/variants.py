"""The paper's four agents (Table III), each paired with the env it expects."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from lcrs_agent.agent import LCRSAgent
from lcrs_agent.config import LCRSConfig


@dataclass(frozen=True)
class VariantSpec:
    """A variant: whether it generates macros, whether its state includes alpha, and its Step 3 default.

    ``max_repeats`` is the variant's default for :attr:`LCRSConfig.max_repeats`:
    the macro variants repeat a rule under Step 3 (s' = s); the variants without
    macros are per-step SARSA (Table III: "applies sarsa to each rule"), one
    selection by eq. (8) and one update by eq. (19) with T = 1 per step.
    """

    name: str
    macros: bool
    swept_flag: bool
    description: str
    max_repeats: int
    belief: bool = False
    """alpha from a belief over the noisy swept flag (:class:`lcrs_agent.belief.BeliefFlag`)."""
    config: tuple[tuple[str, Any], ...] = ()
    """LCRSConfig fields the variant sets (``lcrs_copycombine``: ``copy_primitives=True``)."""


VARIANTS: dict[str, VariantSpec] = {
    v.name: v
    for v in (
        VariantSpec("lcrs", True, True, "LCRS: 54 states (sensors + alpha), macro actions", 2),
        VariantSpec("sarsa_s", False, True, "sarsa_s: 54 states, per-step SARSA on primitive rules", 0),
        VariantSpec("sarsa_m", True, False, "sarsa_m: 27 states (no alpha, HideSweptFlag), macro actions", 2),
        VariantSpec("sarsa", False, False, "sarsa: 27 states, per-step SARSA on primitive rules", 0),
        VariantSpec(
            "lcrs_robust", True, True, "LCRS on a belief over alpha under swept_flip_prob (lcrs_agent.belief)", 2, True
        ),
        VariantSpec(
            "lcrs_copycombine",
            True,
            True,
            "LCRS whose Step 3 never combines into a Step-0 macro: it adds a copy (docs/lcrs.md, the trap)",
            2,
            config=(("copy_primitives", True),),
        ),
    )
}


def variant_spec(name: str) -> VariantSpec:
    try:
        return VARIANTS[name]
    except KeyError:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {name!r}") from None


def variant_config(name: str, **overrides: Any) -> LCRSConfig:
    """The variant's LCRSConfig: Table II defaults, ``macros`` fixed by the variant, its Step 3 default.

    ``max_repeats`` may be overridden (the Step 3 ablation of sarsa and sarsa_s).
    """
    spec = variant_spec(name)
    LCRSConfig(**overrides)  # each value checked on its own first: macros=1 is not macros=True
    if "macros" in overrides and overrides["macros"] is not spec.macros:
        raise ValueError(
            f"macros={overrides['macros']!r} contradicts variant {name!r}, which has macros={spec.macros}; "
            "choose another variant instead"
        )
    fixed = dict(spec.config)
    clash = [k for k in fixed if k in overrides and overrides[k] != fixed[k]]
    if clash:
        raise ValueError(
            f"{clash[0]}={overrides[clash[0]]!r} contradicts variant {name!r}, which sets {fixed[clash[0]]!r}"
        )
    return LCRSConfig(**{"max_repeats": spec.max_repeats, **overrides, **fixed, "macros": spec.macros})


def make_variant_env(name: str, **env_kwargs: Any) -> gym.Env:
    """``SweepField-v0`` as the variant sees it (with ``HideSweptFlag`` for sarsa and sarsa_m)."""
    import sweep_env

    variant_spec(name)  # a clear error for an unknown variant, before any env is made
    mode = env_kwargs.get("obs_mode", "discrete")
    if mode != "discrete":
        raise ValueError(f"obs_mode={mode!r}: the tabular variants read the paper's 54 states, obs_mode='discrete'")
    return variant_wrap(name, gym.make(sweep_env.ENV_ID, **env_kwargs))


def variant_wrap(name: str, env: gym.Env) -> gym.Env:
    """A SweepField-v0 env as variant ``name`` sees it: its swept flag hidden (sarsa, sarsa_m) or read through a
    belief (lcrs_robust)."""
    import sweep_env

    spec = variant_spec(name)
    if spec.belief:
        from lcrs_agent.belief import BeliefFlag

        return BeliefFlag(env, env.unwrapped.config.swept_flip_prob)  # the robot knows its sensor's error rate
    return env if spec.swept_flag else sweep_env.HideSweptFlag(env)


def make_variant(
    name: str, *, seed: int | None = 0, agent_config: dict[str, Any] | LCRSConfig | None = None, **env_kwargs: Any
) -> tuple[gym.Env, LCRSAgent]:
    """(env, agent) for a variant, wired so the agent's state space matches the env's.

    ``env_kwargs`` go to ``gym.make("SweepField-v0", ...)``; ``agent_config``
    overrides LCRSConfig fields: a dict, or an LCRSConfig, whose fields left at their defaults take the
    variant's values (a ``macros`` that contradicts the variant is an error naming the field).
    """
    if isinstance(agent_config, LCRSConfig):  # the fields the user set: the rest take the variant's values
        default = LCRSConfig()
        agent_config = {
            f.name: getattr(agent_config, f.name)
            for f in dataclasses.fields(LCRSConfig)
            if getattr(agent_config, f.name) != getattr(default, f.name)
        }
    config = variant_config(name, **(agent_config or {}))
    env = make_variant_env(name, **env_kwargs)
    agent = LCRSAgent.for_env(env, config, seed=seed)
    agent.metadata = {"variant": name, "env_kwargs": {k: v for k, v in env_kwargs.items() if _jsonable(v)}}
    return env, agent


def _jsonable(v: Any) -> bool:
    return isinstance(v, int | float | str | bool | type(None)) or (
        isinstance(v, list | tuple) and all(isinstance(x, int | float) for x in v)
    )
