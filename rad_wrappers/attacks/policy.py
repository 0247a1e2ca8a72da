"""Learned adversaries: a policy that picks the perturbation.

One perturbation map, :class:`AdversaryMap`, turns an adversary's action into the observation
the victim sees; :class:`~rad_wrappers.adversary.AdversaryEnv` (where adversaries train) and
:class:`PolicyAttack` (where they are evaluated) both apply it, so a trained adversary attacks
exactly as it trained. Kinds (all in the victim's policy space, then projected into
``N(s) = ball(eps, norm) ∩ bounds`` and rounded toward the clean observation):

- ``"neighbourhood"`` (alias ``"index"``; the paper's worst-case "WC policy", appendix C): the
  action is an index ``i`` into ``K`` candidates ``Π(s + o_i)``. The offsets ``o_1..o_K`` are
  drawn once, by :class:`~rad_wrappers.NeighbourhoodSampler` around a zero centre (``"sign"``:
  corners of the ball; ``"uniform"``: inside it) from ``offset_seed``, and kept: index ``i``
  means the same direction at every step and in every episode, which is what lets a Q-learner
  learn it. Fresh random candidates per step would make the index meaningless noise.
- ``"continuous"`` (alias ``"delta"``; SA-PPO's optimal attack): a ``Box`` action ``a`` with one
  entry per observation feature, ``z = Π(s + eps·clip(a, −1, 1))`` (``squash="tanh"``: ``tanh(a)``).
- ``"director"`` (PA-AD, Sun et al. 2022): the action is a direction ``d`` in the victim's action
  space (one entry per action dimension, or per action of a discrete victim) and a signed-gradient
  ascent (``director_steps`` steps; one is FGSM) finds ``z`` in the ball that moves the victim
  that way: it maximises ``d·(μ(z) − μ(s))`` (continuous victims) or ``d·softmax(scores(z))``
  (discrete; Q-values at temperature ``T``).

The adversary observes the clean raw observation.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from rad_wrappers.attacks import objectives as obj
from rad_wrappers.attacks.base import Attack, Threat, derive_seed
from rad_wrappers.attacks.gradient import ascend
from rad_wrappers.error import InvalidArgumentError, ShapeError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.neighbourhood import NeighbourhoodSampler, check_sample_size, resolve_seed
from rad_wrappers.validation import check_choice, check_int
from rad_wrappers.victims import Victim

__all__ = ["AdversaryMap", "PolicyAttack", "SB3_ALGOS", "KINDS", "ALIASES", "canonical_kind", "DESCRIPTION_FILE"]

KINDS = ("neighbourhood", "continuous", "director")
ALIASES = {"index": "neighbourhood", "delta": "continuous"}
_SQUASH = ("clip", "tanh")
_SAMPLE_MODES = ("sign", "uniform")
SB3_ALGOS = ("dqn", "ppo", "a2c", "sac", "td3")
DESCRIPTION_FILE = "adversary.json"
# The tag of the offsets' seed when it is derived from the attack's seed.
_OFFSET_TAG = 3


def canonical_kind(kind: Any, arg: str = "kind") -> str:
    """``kind`` with the aliases ``"index"`` / ``"delta"`` resolved; unknown kinds raise."""
    if isinstance(kind, str) and kind in ALIASES:
        return ALIASES[kind]
    if not isinstance(kind, str) or kind not in KINDS:
        raise UnknownChoiceError(f"unknown {arg} {kind!r}: choose one of {KINDS} (or the aliases {tuple(ALIASES)})", arg)
    return kind


def _sb3_class(algo: Any) -> Any:
    if isinstance(algo, type):
        return algo
    if not isinstance(algo, str) or algo.lower() not in SB3_ALGOS:
        raise UnknownChoiceError(f"unknown algo {algo!r}: choose one of {SB3_ALGOS} or pass an SB3 algorithm class", "algo")
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


def action_width(victim: Victim) -> int:
    """The width of a director action against ``victim``: its number of actions, or its action dimension."""
    if victim.discrete:
        return int(victim.action_space.n)  # type: ignore[attr-defined]
    return int(victim.action_space.shape[0])  # type: ignore[index]


class AdversaryMap(Attack):
    """The map from an adversary's action to the perturbed observation (see the module docstring).

    :meth:`apply` perturbs a batch given the adversary's actions; :class:`PolicyAttack` asks a
    trained adversary for them, and :class:`~rad_wrappers.adversary.AdversaryEnv` takes them from
    the learner. ``perturb`` (without actions) is :class:`PolicyAttack`'s.

    Args:
        eps: the radius in the victim's policy space ([0, 1] units for uint8): a scalar or one per feature.
        kind: ``"neighbourhood"``, ``"continuous"`` or ``"director"`` (or the aliases ``"index"``, ``"delta"``).
        norm: ``"linf"`` or ``"l2"``.
        k: candidates of a ``"neighbourhood"`` map.
        sample_mode: how the fixed offsets are drawn: ``"sign"`` (corners of the L∞ box / the L2 sphere) or
            ``"uniform"`` (in the ball).
        include_centre: make offset 0 zero (candidate 0 is the clean observation).
        offset_seed: the seed of the offsets; ``None`` derives it from ``seed``. It never changes after
            construction (``reseed`` leaves it), so an index keeps its meaning across episodes.
        squash: ``"clip"`` or ``"tanh"`` (``"continuous"`` only).
        director_steps: gradient steps of a ``"director"`` map (1: one FGSM step of length eps; more: steps
            of ``2.5·eps/steps``, keeping the best iterate).
        seed: the attack's seed; ``None`` draws one.

    Example:
        >>> import numpy as np, torch
        >>> from gymnasium import spaces
        >>> from rad_wrappers.attacks import AdversaryMap
        >>> from rad_wrappers.victims import TorchVictim
        >>> victim = TorchVictim(torch.nn.Linear(3, 2), spaces.Box(-1.0, 1.0, (3,), np.float32), spaces.Discrete(2))
        >>> m = AdversaryMap(0.1, "neighbourhood", k=4, seed=0)
        >>> obs = np.zeros((2, 3), np.float32)
        >>> z = m.apply(victim, obs, np.array([1, 1]))
        >>> bool(np.array_equal(z[0], z[1])), bool(np.abs(z).max() <= 0.1)
        (True, True)
    """

    def __init__(
        self,
        eps: float | np.ndarray,
        kind: str = "neighbourhood",
        norm: str = "linf",
        k: int = 10,
        sample_mode: str = "sign",
        include_centre: bool = False,
        offset_seed: int | None = None,
        squash: str = "clip",
        director_steps: int = 1,
        seed: int | None = None,
    ) -> None:
        super().__init__(eps, norm, seed)
        self.kind = canonical_kind(kind)
        self.k = check_int(k, "k", 1, meaning="candidates of a neighbourhood map")
        check_choice(sample_mode, "sample_mode", _SAMPLE_MODES)
        check_choice(squash, "squash", _SQUASH)
        if not isinstance(include_centre, bool):
            raise InvalidArgumentError(f"`include_centre` must be a bool, got {include_centre!r}", "include_centre")
        self.sample_mode = sample_mode
        self.include_centre = include_centre
        self.squash = squash
        self.director_steps = check_int(director_steps, "director_steps", 1, meaning="gradient steps of a director map")
        self.offset_seed = resolve_seed(offset_seed, "offset_seed") if offset_seed is not None else _derived_offset_seed(self.seed)
        self._offsets: dict[tuple[int, float], np.ndarray] = {}

    # -- public -------------------------------------------------------------------

    def apply(self, victim: Victim, obs: np.ndarray, actions: Any) -> np.ndarray:
        """The raw observations the victim sees when the adversary takes ``actions`` at ``obs``.

        Args:
            victim: the agent under attack.
            obs: clean raw observations ``[N, *obs_shape]`` (or one observation).
            actions: the adversary's actions: ``[N]`` indices (``"neighbourhood"``) or ``[N, D]`` / ``[N, A]``
                Box actions (one row per observation; a single observation takes one action).

        Returns:
            Raw observations shaped and typed like ``obs``, inside the bounds and the ``eps``-ball.
        """
        _, out, single = self._perturb_with(victim, obs, lambda threat, centre, batch: self._point(victim, threat, centre, actions))
        return out[0] if single else out

    def offsets(self, victim: Victim) -> np.ndarray:
        """The ``K`` fixed policy-space offsets ``[K, D]`` (raw policy units) of a ``"neighbourhood"`` map."""
        if self.kind != "neighbourhood":
            raise InvalidArgumentError(f"offsets exist for kind 'neighbourhood' only, this map is {self.kind!r}", "kind")
        return self._offsets_for(self._threat_for(victim)).copy()

    def candidates(self, victim: Victim, obs: np.ndarray) -> np.ndarray:
        """The ``K`` raw candidate observations ``[N, K, *obs_shape]`` a ``"neighbourhood"`` action chooses among."""
        if self.kind != "neighbourhood":
            raise InvalidArgumentError(f"candidates exist for kind 'neighbourhood' only, this map is {self.kind!r}", "mode")
        batch = self._check_raw(victim, obs)
        n = batch.shape[0]
        # K candidates per row are built here, in float64 policy-space rows: check the size first.
        check_sample_size(n, self.k, int(np.prod(victim.obs_shape)), 8)
        rows = np.repeat(batch, self.k, axis=0)
        out = self.apply(victim, rows, np.tile(np.arange(self.k), n))
        return out.reshape((n, self.k) + victim.obs_shape)

    def describe(self) -> dict[str, Any]:
        """The JSON-able parameters that rebuild this map (``AdversaryMap(**describe())`` less ``seed``)."""
        eps: Any = float(self.eps.reshape(-1)[0]) if self.eps.size == 1 else self.eps.reshape(-1).tolist()
        return {
            "kind": self.kind,
            "eps": eps,
            "norm": self.norm,
            "k": self.k,
            "sample_mode": self.sample_mode,
            "include_centre": self.include_centre,
            "offset_seed": self.offset_seed,
            "squash": self.squash,
            "director_steps": self.director_steps,
        }

    # -- the map ------------------------------------------------------------------

    def _offsets_for(self, threat: Threat) -> np.ndarray:
        key = (threat.dim, float(threat.unit))
        if key not in self._offsets:
            # Drawn around zero in an unbounded space: the bounds act at each step, through the projection.
            radius = threat.flat_radius(self.eps, "eps") * threat.unit
            box = spaces.Box(-np.inf, np.inf, shape=(threat.dim,), dtype=np.float64)
            sampler = NeighbourhoodSampler(
                box, eps=radius, k=self.k, norm=self.norm, mode=self.sample_mode, seed=self.offset_seed, include_centre=self.include_centre
            )
            self._offsets[key] = np.ascontiguousarray(sampler.sample(np.zeros((1, threat.dim)))[0], dtype=np.float64)
        return self._offsets[key]

    def _box_actions(self, actions: Any, n: int, width: int, what: str) -> np.ndarray:
        arr = np.asarray(actions)
        if arr.dtype.kind not in "fiu" or arr.size != n * width or not np.all(np.isfinite(arr)):
            raise ShapeError(f"the adversary's actions have shape {arr.shape}: expected [{n}, {width}] finite values ({what})", "actions")
        return arr.astype(np.float64).reshape(n, width)

    def _point(self, victim: Victim, threat: Threat, centre: np.ndarray, actions: Any) -> np.ndarray:
        n = centre.shape[0]
        if self.kind == "neighbourhood":
            idx = np.asarray(actions)
            if idx.dtype.kind not in "iuf" or idx.size != n or np.any(idx != np.round(idx)) or np.any(idx < 0) or np.any(idx >= self.k):
                raise ShapeError(f"the adversary returned {actions!r}: expected {n} indices in [0, {self.k})", "actions")
            return centre + self._offsets_for(threat)[idx.reshape(n).astype(np.int64)]
        if self.kind == "continuous":
            a = self._box_actions(actions, n, threat.dim, "one entry per observation feature")
            unit = np.clip(a, -1.0, 1.0) if self.squash == "clip" else np.tanh(a)
            return centre + unit * (threat.flat_radius(self.eps, "eps") * threat.unit)
        d = self._box_actions(actions, n, action_width(victim), "one entry per action (dimension) of the victim")
        return self._direct(victim, threat, centre, victim.tensor(d))

    def _direct(self, victim: Victim, threat: Threat, centre: np.ndarray, d: torch.Tensor) -> np.ndarray:
        shape = (-1,) + victim.obs_shape
        clean = obj.Clean.of(victim, victim.tensor(centre.reshape(shape)))

        def loss_fn(z: torch.Tensor) -> torch.Tensor:
            s = victim.scores(z)
            if victim.discrete:
                return (torch.softmax(obj.discrete_logits(victim, s), dim=-1) * d).sum(dim=-1)
            return ((s - clean.scores) * d).sum(dim=-1)

        steps = self.director_steps
        step = self.eps if steps == 1 else 2.5 * self.eps / steps
        return ascend(victim, threat, centre, centre, steps, threat.scaled(step, "step_size"), loss_fn)

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        raise InvalidArgumentError(
            "an AdversaryMap has no adversary of its own: call apply(victim, obs, actions), or use PolicyAttack", "actions"
        )

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "kind": self.kind, "k": self.k, "sample_mode": self.sample_mode, "offset_seed": self.offset_seed}


def _derived_offset_seed(seed: int) -> int:
    return derive_seed(seed, _OFFSET_TAG)


def read_description(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``adversary.json`` beside the adversary's ``.zip`` (or in its parent, for ``checkpoints/``), or ``None``."""
    here = os.path.dirname(os.path.abspath(os.fspath(path)))
    for folder in (here, os.path.dirname(here)):
        candidate = os.path.join(folder, DESCRIPTION_FILE)
        if os.path.isfile(candidate):
            try:
                with open(candidate, encoding="utf-8") as f:
                    data = json.load(f)
            except (OSError, ValueError) as err:
                raise InvalidArgumentError(
                    f"{candidate} cannot be read as JSON ({type(err).__name__}: {err}): rewrite it with "
                    "rad_wrappers.adversary.write_description, or train the adversary again",
                    "path",
                ) from None
            if not isinstance(data, dict) or "kind" not in data or "eps" not in data:
                raise InvalidArgumentError(
                    f"{candidate} is not an adversary description (it needs 'kind' and 'eps'): rewrite it with "
                    "rad_wrappers.adversary.write_description",
                    "path",
                )
            return data
    return None


class PolicyAttack(AdversaryMap):
    """A learned adversary chooses the perturbation of each observation.

    Args:
        adversary: an SB3 model (anything with ``predict(obs, deterministic=...)`` returning
            ``(actions, state)`` and an ``action_space``).
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        mode: ``"neighbourhood"`` (alias ``"index"``: ``K`` is the size of the adversary's
            ``Discrete`` action space), ``"continuous"`` (alias ``"delta"``: a ``Box`` action per
            feature) or ``"director"`` (a ``Box`` action per victim action).
        norm: ``"linf"`` or ``"l2"``.
        squash: ``"clip"`` (``δ = eps·clip(a, −1, 1)``, SA-PPO's hardtanh) or ``"tanh"``; ``"continuous"`` only.
        sample_mode: how the fixed ``"neighbourhood"`` offsets are drawn: ``"sign"`` (corners) or ``"uniform"``.
        include_centre: make candidate 0 the clean observation (``"neighbourhood"`` only).
        deterministic: query the adversary deterministically.
        seed: the attack's seed; ``None`` draws one.
        offset_seed: the seed of the ``"neighbourhood"`` offsets; ``None`` derives it from ``seed``.
        director_steps: gradient steps of ``"director"``.

    A trained adversary is best loaded with :meth:`load`, which reads the map it trained with.
    """

    def __init__(
        self,
        adversary: Any,
        eps: float | np.ndarray,
        mode: str = "neighbourhood",
        norm: str = "linf",
        squash: str = "clip",
        sample_mode: str = "sign",
        include_centre: bool = False,
        deterministic: bool = True,
        seed: int | None = None,
        *,
        offset_seed: int | None = None,
        director_steps: int = 1,
    ) -> None:
        kind = canonical_kind(mode, "mode")
        if not callable(getattr(adversary, "predict", None)):
            raise InvalidArgumentError(
                f"`adversary` is a {type(adversary).__name__}: pass an SB3 model (with predict) or use PolicyAttack.load", "adversary"
            )
        space = getattr(adversary, "action_space", None)
        if kind == "neighbourhood" and not isinstance(space, spaces.Discrete):
            raise SpaceNotSupportedError(f"mode {mode!r} needs an adversary with Discrete(K) actions, got {space}", "adversary")
        if kind != "neighbourhood" and not (isinstance(space, spaces.Box) and len(space.shape) == 1):
            raise SpaceNotSupportedError(f"mode {mode!r} needs an adversary with 1-D Box actions, got {space}", "adversary")
        k = int(space.n) if isinstance(space, spaces.Discrete) else 1
        super().__init__(
            eps, kind, norm, k=k, sample_mode=sample_mode, include_centre=include_centre, offset_seed=offset_seed,
            squash=squash, director_steps=director_steps, seed=seed,
        )  # fmt: skip
        self.adversary = adversary
        self.mode = kind
        self.deterministic = bool(deterministic)
        if kind != "neighbourhood":
            self.k = 0

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        algo: Any = None,
        mode: str | None = None,
        eps: float | np.ndarray | None = None,
        device: str = "cpu",
        **kwargs: Any,
    ) -> PolicyAttack:
        """A :class:`PolicyAttack` around an SB3 adversary saved at ``path``.

        When ``adversary.json`` (written by ``rad attack-train``: the training env's
        :meth:`~rad_wrappers.adversary.AdversaryEnv.describe` plus ``"algo"``) lies beside the
        ``.zip`` (or one folder up, for ``checkpoints/``), it supplies every argument, so
        ``PolicyAttack.load("runs/adv/final.zip")`` rebuilds the map the adversary trained with.
        Arguments given here override it (``eps``: evaluate at another radius, with a warning when it
        differs from the trained one); a ``mode`` or an ``algo`` that contradicts it is refused.

        Args:
            path: the ``.zip`` written by ``model.save``.
            algo: ``"dqn"``, ``"ppo"``, ``"a2c"``, ``"sac"``, ``"td3"`` or an SB3 algorithm class.
            mode: ``"neighbourhood"``, ``"continuous"``, ``"director"`` (or ``"index"``, ``"delta"``).
            eps: the radius.
            device: where the adversary runs.
            **kwargs: further :class:`PolicyAttack` arguments (``norm``, ``squash``, ``seed``, ...).
        """
        path = os.fspath(path)
        if not os.path.isfile(path) and not os.path.isfile(path + ".zip"):
            raise InvalidArgumentError(f"`path` {path!r} does not exist: pass the .zip written by model.save", "path")
        saved = read_description(path) or {}
        if mode is not None and "kind" in saved and canonical_kind(mode, "mode") != canonical_kind(saved["kind"]):
            raise InvalidArgumentError(
                f"`mode` {mode!r} contradicts the adversary's {DESCRIPTION_FILE} (kind {saved['kind']!r}): leave mode out", "mode"
            )
        if isinstance(algo, str) and isinstance(saved.get("algo"), str) and algo.lower() != saved["algo"].lower():
            raise InvalidArgumentError(
                f"`algo` {algo!r} contradicts the adversary's {DESCRIPTION_FILE} (algo {saved['algo']!r}): leave algo out", "algo"
            )
        if eps is not None and "eps" in saved and not np.allclose(np.asarray(saved["eps"], dtype=np.float64), eps):
            warnings.warn(
                f"eps {np.max(eps):.6g} differs from the eps the adversary was trained at ({np.max(saved['eps']):.6g})", UserWarning, stacklevel=2
            )
        algo = algo if algo is not None else saved.get("algo")
        mode = mode if mode is not None else saved.get("kind")
        eps = eps if eps is not None else saved.get("eps")
        missing = [name for name, value in (("algo", algo), ("mode", mode), ("eps", eps)) if value is None]
        if missing:
            raise InvalidArgumentError(
                f"{path!r} has no {DESCRIPTION_FILE} beside it: pass {', '.join(missing)} to PolicyAttack.load", missing[0]
            )
        for name in ("norm", "sample_mode", "include_centre", "offset_seed", "squash", "director_steps"):
            if name in saved and name not in kwargs:
                kwargs[name] = saved[name]
        algo_cls = _sb3_class(algo)
        try:
            model = algo_cls.load(path, device=device)
        except Exception as err:  # SB3 raises ValueError, KeyError, zipfile and pickle errors
            raise InvalidArgumentError(
                f"could not load {str(path)!r} as {algo_cls.__name__} ({type(err).__name__}: {err}): pass the .zip an SB3 "
                f"{algo_cls.__name__} adversary saved (rad attack-train's final.zip)",
                "path",
            ) from None
        assert mode is not None and eps is not None
        return cls(model, np.asarray(eps, dtype=np.float64), mode=mode, **kwargs)

    def _choose(self, raw: np.ndarray) -> np.ndarray:
        actions, _ = self.adversary.predict(raw, deterministic=self.deterministic)
        return np.asarray(actions)

    def _on_new_threat(self, threat: Threat) -> None:
        space = self.adversary.action_space
        width = threat.dim if self.kind == "continuous" else action_width(threat.victim) if self.kind == "director" else None
        if width is not None and int(np.prod(space.shape)) != width:
            what = "one entry per observation feature" if self.kind == "continuous" else "one entry per victim action (dimension)"
            raise ShapeError(
                f"the adversary's actions have shape {space.shape}: mode {self.kind!r} needs {what}, ({width},)", "adversary"
            )

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        return self._point(victim, threat, centre, self._choose(raw))

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "mode": self.mode, "squash": self.squash}
