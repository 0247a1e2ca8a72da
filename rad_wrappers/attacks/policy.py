"""Learned adversaries: a policy that picks the perturbation.

- ``mode="index"``: the adversary has ``Discrete(K)`` actions and picks one of ``K``
  neighbourhood samples of ``N(s)`` (the paper's worst-case "WC policy" adversary, section 5,
  appendix C: a DQN whose output layer has one unit per neighbour).
- ``mode="delta"``: the adversary has ``Box`` actions ``a`` of one entry per observation feature
  and the perturbation is ``δ = eps·clip(a, −1, 1)`` (SA-PPO's optimal adversary applies
  ``hardtanh`` to its mean) or ``eps·tanh(a)`` (``squash="tanh"``).

The adversary observes the clean raw observation. Training adversaries is not done here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from rad_wrappers.attacks.base import Attack, Threat
from rad_wrappers.error import InvalidArgumentError, ShapeError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.victims import Victim

__all__ = ["PolicyAttack", "SB3_ALGOS"]

_MODES = ("index", "delta")
_SQUASH = ("clip", "tanh")
SB3_ALGOS = ("dqn", "ppo", "a2c", "sac", "td3")


def _sb3_class(algo: Any) -> Any:
    if isinstance(algo, type):
        return algo
    if not isinstance(algo, str) or algo.lower() not in SB3_ALGOS:
        raise UnknownChoiceError(f"unknown algo {algo!r}: choose one of {SB3_ALGOS} or pass an SB3 algorithm class", "algo")
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


class PolicyAttack(Attack):
    """A learned adversary chooses the perturbation of each observation.

    Args:
        adversary: an SB3 model (anything with ``predict(obs, deterministic=...)`` returning
            ``(actions, state)`` and an ``action_space``).
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        mode: ``"index"`` (choose among ``K`` neighbourhood samples; ``K`` is the size of the
            adversary's ``Discrete`` action space) or ``"delta"`` (a ``Box`` action per feature).
        norm: ``"linf"`` or ``"l2"``.
        squash: ``"clip"`` (``δ = eps·clip(a, −1, 1)``, SA-PPO's hardtanh) or ``"tanh"``; ``"delta"`` only.
        sample_mode: how ``"index"`` candidates are drawn: ``"uniform"`` in the ball or ``"sign"`` (corners).
        include_centre: make candidate 0 the clean observation (``"index"`` only).
        deterministic: query the adversary deterministically.
        seed: the seed of the candidates; ``None`` draws one.
    """

    def __init__(
        self,
        adversary: Any,
        eps: float | np.ndarray,
        mode: str = "index",
        norm: str = "linf",
        squash: str = "clip",
        sample_mode: str = "uniform",
        include_centre: bool = False,
        deterministic: bool = True,
        seed: int | None = None,
    ) -> None:
        super().__init__(eps, norm, seed)
        if not isinstance(mode, str) or mode not in _MODES:
            raise UnknownChoiceError(f"unknown mode {mode!r}: choose one of {_MODES}", "mode")
        if squash not in _SQUASH:
            raise UnknownChoiceError(f"unknown squash {squash!r}: choose one of {_SQUASH}", "squash")
        if sample_mode not in ("uniform", "sign"):
            raise UnknownChoiceError(f"unknown sample_mode {sample_mode!r}: choose 'uniform' or 'sign'", "sample_mode")
        if not callable(getattr(adversary, "predict", None)):
            raise InvalidArgumentError(
                f"`adversary` is a {type(adversary).__name__}: pass an SB3 model (with predict) or use PolicyAttack.load", "adversary"
            )
        space = getattr(adversary, "action_space", None)
        if mode == "index" and not isinstance(space, spaces.Discrete):
            raise SpaceNotSupportedError(f"mode 'index' needs an adversary with Discrete(K) actions, got {space}", "adversary")
        if mode == "delta" and not isinstance(space, spaces.Box):
            raise SpaceNotSupportedError(f"mode 'delta' needs an adversary with Box actions (one per feature), got {space}", "adversary")
        self.adversary = adversary
        self.mode = mode
        self.squash = squash
        self.sample_mode = sample_mode
        self.include_centre = bool(include_centre)
        self.deterministic = bool(deterministic)
        self.k = int(space.n) if isinstance(space, spaces.Discrete) else 0
        self._candidates: NeighbourhoodSampler | None = None

    @classmethod
    def load(cls, path: str, algo: Any, mode: str, eps: float | np.ndarray, device: str = "cpu", **kwargs: Any) -> PolicyAttack:
        """A :class:`PolicyAttack` around an SB3 adversary saved at ``path``.

        Args:
            path: the ``.zip`` written by ``model.save``.
            algo: ``"dqn"``, ``"ppo"``, ``"a2c"``, ``"sac"``, ``"td3"`` or an SB3 algorithm class.
            mode: ``"index"`` or ``"delta"``.
            eps: the radius.
            device: where the adversary runs.
            **kwargs: further :class:`PolicyAttack` arguments (``norm``, ``squash``, ``seed``, ...).
        """
        algo_cls = _sb3_class(algo)
        try:
            model = algo_cls.load(path, device=device)
        except FileNotFoundError:
            raise InvalidArgumentError(f"`path` {path!r} does not exist: pass the .zip written by model.save", "path") from None
        return cls(model, eps, mode=mode, **kwargs)

    def _on_new_threat(self, threat: Threat) -> None:
        space = self.adversary.action_space
        if self.mode == "delta" and int(np.prod(space.shape)) != threat.dim:
            raise ShapeError(
                f"the adversary's actions have shape {space.shape} but the victim's observations {threat.obs_shape}: "
                "mode 'delta' needs one action entry per observation feature",
                "adversary",
            )
        if self.mode == "index":
            self._candidates = self._make_sampler(threat)

    def _make_sampler(self, threat: Threat) -> NeighbourhoodSampler:
        return threat.sampler(self.eps, self.k, self.sample_mode, tag=3, include_centre=self.include_centre)

    def _choose(self, raw: np.ndarray) -> np.ndarray:
        actions, _ = self.adversary.predict(raw, deterministic=self.deterministic)
        return np.asarray(actions)

    def candidates(self, victim: Victim, obs: np.ndarray) -> np.ndarray:
        """The ``K`` raw candidate observations ``[N, K, *obs_shape]`` the next ``"index"`` call would choose among.

        Draws from (and advances) the same streams as :meth:`perturb`.
        """
        if self.mode != "index":
            raise InvalidArgumentError("candidates exist in mode 'index' only", "mode")
        batch = self._check_raw(victim, obs)
        threat = self._threat_for(victim)
        centre = np.ascontiguousarray(victim.to_policy_space(batch).reshape(batch.shape[0], threat.dim))
        assert self._candidates is not None
        cand = self._candidates.sample(centre)
        flat_clean = np.repeat(batch.reshape(batch.shape[0], threat.dim), self.k, axis=0)
        out = threat.to_raw(flat_clean, cand.reshape(-1, threat.dim))
        return out.reshape((batch.shape[0], self.k) + victim.obs_shape)

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        n = centre.shape[0]
        choice = self._choose(raw)
        if self.mode == "index":
            assert self._candidates is not None
            cand = self._candidates.sample(centre)
            idx = choice.reshape(-1).astype(np.int64)
            if idx.shape != (n,) or np.any(idx < 0) or np.any(idx >= self.k):
                raise ShapeError(f"the adversary returned {choice!r}: expected {n} indices in [0, {self.k})", "adversary")
            return cand[np.arange(n), idx]
        a = choice.reshape(n, -1).astype(np.float64)
        if a.shape != (n, threat.dim) or not np.all(np.isfinite(a)):
            raise ShapeError(f"the adversary returned actions of shape {choice.shape}: expected [{n}, {threat.dim}], finite", "adversary")
        unit = np.clip(a, -1.0, 1.0) if self.squash == "clip" else np.tanh(a)
        return centre + unit * (threat.flat_radius(self.eps, "eps") * threat.unit)

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "mode": self.mode, "k": self.k, "squash": self.squash}
