"""Attack schedules: which step of which episode an adversary may perturb.

A schedule is a pure function of ``(step, episode)`` (both 0-based), so it needs no
state, gives the same answer whatever order it is asked in, and serves a vector env
with one Rust call per step. The paper's testing protocol (appendix C) is
:class:`Every`: attack every ``t_adv`` steps (2 on highway, 5 on Atari), the interval
shifted by one between episodes, so that across ``t_adv`` consecutive episodes every
step index is attacked exactly once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from rad_wrappers import _core
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.validation import MAX_INDEX, check_fraction, check_int

__all__ = ["Schedule", "Every", "Always", "Never", "Bernoulli", "ccer_weight"]


def _as_index_array(values: np.ndarray | list[int] | int, arg: str) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(values))
    except (TypeError, ValueError, OverflowError):
        arr = np.asarray([], dtype=object)
    # Python ints beyond int64/uint64 come as object arrays: as out of range as negatives.
    if arr.dtype.kind not in "iu" or (arr.size and (int(arr.min()) < 0 or int(arr.max()) > MAX_INDEX)):
        raise InvalidArgumentError(f"`{arg}` must hold integers in [0, {MAX_INDEX}] (0-based indices), got {values!r}", arg)
    return arr.astype(np.uint64)


class Schedule(ABC):
    """Says whether step ``step`` of episode ``episode`` is attacked."""

    def attacked(self, step: int, episode: int) -> bool:
        """Whether step ``step`` (0-based) of episode ``episode`` (0-based) is attacked."""
        return bool(self.mask(np.asarray([step]), np.asarray([episode]))[0])

    @abstractmethod
    def mask(self, steps: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        """Whether each ``(steps[i], episodes[i])`` pair is attacked, as a bool array."""

    def _pairs(self, steps: np.ndarray, episodes: np.ndarray) -> tuple[list[int], list[int]]:
        s, e = _as_index_array(steps, "steps"), _as_index_array(episodes, "episodes")
        if e.size == 1 and s.size != 1:
            e = np.full(s.shape, e[0])
        return s.tolist(), e.tolist()


class Every(Schedule):
    """Attack step ``t`` of episode ``e`` iff ``t ≡ e + offset (mod t_adv)``.

    Episode 0 is attacked at steps ``offset, offset + t_adv, …``, episode 1 one step
    later, and so on: across ``t_adv`` consecutive episodes every step is attacked once.

    Args:
        t_adv: the attack interval (>= 1; 1 attacks every step).
        offset: the attacked phase of episode 0.

    Example:
        >>> from rad_wrappers.schedules import Every
        >>> s = Every(2)
        >>> [s.attacked(t, 0) for t in range(4)], [s.attacked(t, 1) for t in range(4)]
        ([True, False, True, False], [False, True, False, True])
    """

    def __init__(self, t_adv: int, offset: int = 0) -> None:
        self.t_adv = check_int(t_adv, "t_adv", 1, meaning="the attack interval")
        self.offset = check_int(offset, "offset", 0, meaning="the attacked phase of episode 0")

    def mask(self, steps: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        s, e = self._pairs(steps, episodes)
        return _core.every_mask(s, e, self.t_adv, self.offset)

    def __repr__(self) -> str:
        return f"Every({self.t_adv})" if self.offset == 0 else f"Every({self.t_adv}, offset={self.offset})"


class Always(Every):
    """Attack every step (``Every(1)``)."""

    def __init__(self) -> None:
        super().__init__(1)

    def __repr__(self) -> str:
        return "Always()"


class Never(Schedule):
    """Attack no step (the clean baseline, with the same ``info`` fields)."""

    def mask(self, steps: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        s, _ = self._pairs(steps, episodes)
        return np.zeros(len(s), dtype=bool)

    def __repr__(self) -> str:
        return "Never()"


class Bernoulli(Schedule):
    """Attack each step with probability ``p``, a seeded draw owned by ``(seed, episode, step)``.

    Args:
        p: the attack probability, in [0, 1].
        seed: seed of the draws (``None``: fresh entropy).

    Example:
        >>> from rad_wrappers.schedules import Bernoulli
        >>> s = Bernoulli(0.3, seed=0)
        >>> bool(s.attacked(5, 2) == Bernoulli(0.3, seed=0).attacked(5, 2))
        True
    """

    p: float
    seed: int

    def __init__(self, p: float, seed: int | None = None) -> None:
        self.p = check_fraction(p, "p", meaning="the attack probability")
        self.seed = resolve_seed(seed)

    def mask(self, steps: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        s, e = self._pairs(steps, episodes)
        return _core.bernoulli_mask(s, e, self.p, self.seed)

    def __repr__(self) -> str:
        return f"Bernoulli({self.p}, seed={self.seed})"


def ccer_weight(elapsed: float, w_max: float = 0.8, ramp: float = 1.0) -> float:
    """RAD-PPO's weight ``w`` of ``norm(A^CCER)`` after a fraction ``elapsed`` ∈ [0, 1] of training.

    ``w = min(1, w_max · min(1, elapsed / ramp))`` (``min(1, w_max)`` when ``ramp = 0``): a linear rise
    from 0 to ``w_max`` over the first ``ramp`` of training, capped at 1 as the authors' code caps its
    ``q_weight``; with the defaults, the authors' ``linear`` schedule ``0.8 · t / T``. One definition for
    :meth:`rad_wrappers.sb3.RadPPO.ccer_weight` and :class:`rad_wrappers.torchrl.RadPPOLoss`.

    Example:
        >>> from rad_wrappers.schedules import ccer_weight
        >>> ccer_weight(0.25), ccer_weight(1.0), ccer_weight(0.1, ramp=0.0), ccer_weight(0.5, w_max=3.0)
        (0.2, 0.8, 0.8, 1.0)
    """
    elapsed = min(1.0, max(0.0, float(elapsed)))
    rise = 1.0 if ramp == 0 else min(1.0, elapsed / ramp)
    return min(1.0, w_max * rise)
