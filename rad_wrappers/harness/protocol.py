"""The testing protocol of one evaluation, as one frozen dataclass (appendix C, "Testing Details").

``rad eval``'s flags, the bench's eval cells and :func:`rad_wrappers.evaluate.evaluate`'s keyword
arguments all become an :class:`EvalProtocol`; :func:`rad_wrappers.evaluate.run_protocol` runs it.
Its fields are checked once, here, and the defaults that depend on the env (``t_adv``) or the attack
(``eps``, the timed attack's ``budget``) are filled in, so the protocol written into a result's
``config`` is the one that ran.

Example:
    >>> from rad_wrappers.harness.protocol import EvalProtocol
    >>> p = EvalProtocol("highway-fast-v0", attack="pgd", episodes=50)
    >>> p.t_adv, round(p.eps * 255, 6), p.norm   # the paper's interval on highway, 3/255 by default
    (2, 3.0, 'linf')
    >>> EvalProtocol("CartPole-v1", attack="timed").budget   # the timed attack's default share of steps
    0.25
    >>> EvalProtocol("CartPole-v1", episodes=0)
    Traceback (most recent call last):
    ...
    rad_wrappers.error.InvalidArgumentError: `episodes` must be an int in [1, 9223372036854775807], got 0
    >>> EvalProtocol("CartPole-v1", attack="pgd", m=3)
    Traceback (most recent call last):
    ...
    rad_wrappers.error.InvalidArgumentError: `m` applies to the critical attack, not 'pgd': drop it
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.harness.families import default_t_adv
from rad_wrappers.validation import check_choice, check_int, check_real

__all__ = ["ATTACKS", "DEFAULT_EPS", "EvalProtocol"]

#: The radius when none is given: the paper's 3/255 (the policy attack takes its adversary's own).
DEFAULT_EPS = 3 / 255

#: The attacks: ``none`` is the clean baseline with the same bookkeeping.
ATTACKS = ("none", "random", "fgsm", "pgd", "mad", "policy", "timed", "critical")

_NORMS = ("linf", "l2")
_MODES = ("auto", "neighbourhood", "continuous", "director", "index", "delta")


#: The fields that only one attack reads: given to another attack they would be ignored, so they are refused.
ATTACK_FIELDS = {
    "beta": "timed", "budget": "timed",
    "m": "critical", "n": "critical", "delta": "critical", "max_sequences": "critical", "damage": "critical",
    "adversary_algo": "policy",
}  # fmt: skip


def _optional_int(value: Any, arg: str, low: int) -> int | None:
    return None if value is None else check_int(value, arg, low)


def _optional_real(value: Any, arg: str, low: float = -math.inf, high: float = math.inf) -> float | None:
    return None if value is None else check_real(value, arg, low, high)


@dataclass(frozen=True)
class EvalProtocol:
    """How one evaluation is run: episodes, seeds, the attack and its schedule.

    Episode ``i`` is reset with seed ``seed + i``. The attacks of the ``Every(t_adv)`` schedule hit every
    ``t_adv``-th step, and the phase moves by one step between episodes (and by ``repeat`` between
    repeats), so over ``t_adv`` episodes every step index is attacked once.

    Attributes:
        env_id: the Gymnasium id (made by :func:`rad_wrappers.harness.make_env`, ``purpose="eval"``).
        attack: one of :data:`ATTACKS`.
        eps: the radius in the policy's input space; ``None``: :data:`DEFAULT_EPS`, or for ``policy`` the
            adversary's own (its ``adversary.json``).
        norm: ``"linf"`` or ``"l2"``.
        episodes: episodes per evaluation (the paper: 50 seeds).
        seed: the first episode's seed, also the seed of the attack's draws (for repeat 0).
        repeat: which repeat of the same seeds (the paper: 10 repeats); repeat ``r`` draws the attack's
            randomness from ``(seed, r)`` and shifts the attacked phase by ``r``.
        t_adv: the attack interval; ``None``: 2 on highway, 5 on Atari, else 1.
        attack_kwargs: further arguments of the attack class (``steps``, ``sgld_noise``, ``objective``).
        beta, budget: ``timed``: attack where the victim's preference ``>= beta``, or the top ``budget``
            share of steps (default ``budget=0.25``).
        m, n, delta, max_sequences, damage: ``critical``: horizon, forced steps, damage threshold,
            sequences per plan, damage metric (``None``: CriticalPoint's defaults).
        adversary_algo, adversary_mode: ``policy``: the adversary's algorithm and kind (``auto``: its
            ``adversary.json``'s, else by its action space).
        env_kwargs: keyword arguments of ``gym.make``.
    """

    env_id: str
    attack: str = "none"
    eps: float | None = None
    norm: str = "linf"
    episodes: int = 50
    seed: int = 0
    repeat: int = 0
    t_adv: int | None = None
    attack_kwargs: dict[str, Any] = field(default_factory=dict)
    beta: float | None = None
    budget: float | None = None
    m: int | None = None
    n: int | None = None
    delta: float | None = None
    max_sequences: int | None = None
    damage: str | None = None
    adversary_algo: str | None = None
    adversary_mode: str = "auto"
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        if not isinstance(self.env_id, str) or not self.env_id:
            raise InvalidArgumentError(f"`env_id` must be a registered Gymnasium id, got {self.env_id!r}", "env_id")
        check_choice(self.attack, "attack", ATTACKS)
        check_choice(self.norm, "norm", _NORMS)
        check_choice(self.adversary_mode, "mode", _MODES)
        for name, owner in ATTACK_FIELDS.items():
            if getattr(self, name) is not None and self.attack != owner:
                raise InvalidArgumentError(f"`{name}` applies to the {owner} attack, not {self.attack!r}: drop it", name)
        if self.adversary_mode != "auto" and self.attack != "policy":
            raise InvalidArgumentError(f"`adversary_mode` applies to the policy attack, not {self.attack!r}: drop it", "mode")
        put("episodes", check_int(self.episodes, "episodes", 1))
        put("seed", check_int(self.seed, "seed", 0))
        put("repeat", check_int(self.repeat, "repeat", 0))
        put("t_adv", default_t_adv(self.env_id) if self.t_adv is None else check_int(self.t_adv, "t_adv", 1))
        eps = DEFAULT_EPS if self.eps is None and self.attack != "policy" else self.eps
        put("eps", _optional_real(eps, "eps", low=0.0))
        if self.beta is not None and self.budget is not None:
            raise InvalidArgumentError("give at most one of `beta` and `budget` for the timed attack", "beta")
        put("beta", _optional_real(self.beta, "beta"))
        put("budget", _optional_real(self.budget, "budget", 0.0, 1.0))
        if self.attack == "timed" and self.beta is None and self.budget is None:
            put("budget", 0.25)  # the timed attack's default: the top quarter of steps
        put("m", _optional_int(self.m, "m", 1))
        put("n", _optional_int(self.n, "n", 1))
        put("max_sequences", _optional_int(self.max_sequences, "max_sequences", 1))
        put("delta", _optional_real(self.delta, "delta"))
        if not isinstance(self.attack_kwargs, dict) or not isinstance(self.env_kwargs, dict):
            arg = "attack_kwargs" if not isinstance(self.attack_kwargs, dict) else "env_kwargs"
            raise InvalidArgumentError(f"`{arg}` must be a dict of keyword arguments, got {getattr(self, arg)!r}", arg)
        put("attack_kwargs", dict(self.attack_kwargs))
        put("env_kwargs", dict(self.env_kwargs))

    def attack_options(self) -> dict[str, Any]:
        """The options of the attack wrapper (timed: ``beta``/``budget``; critical: ``m``, ``n``, ``delta``, ``max_sequences``, ``damage``)."""
        keys = ("beta", "budget") if self.attack == "timed" else ("m", "n", "delta", "max_sequences", "damage") if self.attack == "critical" else ()
        return {k: getattr(self, k) for k in keys}

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-able dict."""
        return asdict(self)
