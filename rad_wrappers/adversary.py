"""Adversary environments: the frozen victim plays the task, the learner perturbs what it observes.

:class:`AdversaryEnv` is a Gymnasium env whose agent is the *adversary*. It observes the true
raw observation ``s``; its action picks the perturbed observation ``z ∈ N(s)`` (in the victim's
policy space) through :class:`~rad_wrappers.attacks.AdversaryMap`; the victim acts
deterministically on ``z``; the env steps on that action, and the adversary is paid the negative
of the env's reward. Any SB3 algorithm trains on it unchanged (DQN for ``"neighbourhood"``, PPO
for ``"continuous"`` and ``"director"``), and :class:`~rad_wrappers.attacks.PolicyAttack`
replays the trained adversary through the same map. See docs/adversary.md.

Importing this module registers ``gym.make("rad/Adversary-v0", env=..., victim=..., ...)``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rad_wrappers._io import atomic_write_json
from rad_wrappers.attacks.base import derive_seed
from rad_wrappers.attacks.policy import DESCRIPTION_FILE, AdversaryMap, action_width, canonical_kind, read_description
from rad_wrappers.error import InvalidArgumentError, ShapeError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.validation import check_radius, check_real
from rad_wrappers.victims import Victim

__all__ = ["AdversaryEnv", "ADVERSARY_ID", "write_description", "read_description", "DESCRIPTION_FILE"]

ADVERSARY_ID = "rad/Adversary-v0"
# Seed tags of the random streams an episode seed restarts.
_VICTIM_TAG = 2


def _check_victims(victim: Any) -> list[Victim]:
    victims = [victim] if isinstance(victim, Victim) else list(victim) if isinstance(victim, Sequence) and not isinstance(victim, str) else None
    if not victims or not all(isinstance(v, Victim) for v in victims):
        raise InvalidArgumentError(
            f"`victim` is {type(victim).__name__}: pass a rad_wrappers.victims Victim (from_sb3, TorchVictim, RandomVictim) "
            "or a non-empty sequence of them",
            "victim",
        )
    return victims


def check_weights(weights: Any, n: int, what: str = "victim") -> np.ndarray:
    """``weights`` of a mixture of ``n`` members (``what`` names them in errors), normalised; ``None``: uniform."""
    if weights is None:
        return np.full(n, 1.0 / n)
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"`weights` must be numbers, one per {what}, got {weights!r}", "weights") from None
    if w.shape != (n,):
        raise ShapeError(f"`weights` has shape {w.shape}: pass one weight per {what}, ({n},)", "weights")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
        raise InvalidArgumentError(f"`weights` must be finite, >= 0 and not all zero, got {weights!r}", "weights")
    return w / w.sum()


def _same_actions(a: spaces.Space[Any], b: spaces.Space[Any]) -> bool:
    if isinstance(a, spaces.Discrete) and isinstance(b, spaces.Discrete):
        return int(a.n) == int(b.n)
    return isinstance(a, spaces.Box) and isinstance(b, spaces.Box) and a.shape == b.shape


def _check_spaces(env: gym.Env[Any, Any], victims: list[Victim]) -> None:
    obs_space, act_space = env.observation_space, env.action_space
    for i, v in enumerate(victims):
        name = "victim" if len(victims) == 1 else f"victim[{i}]"
        if not isinstance(obs_space, spaces.Box) or obs_space.shape != v.observation_space.shape or obs_space.dtype != v.observation_space.dtype:
            raise SpaceNotSupportedError(
                f"the env observes {obs_space} but {name} takes {v.observation_space}: pass the env (and wrappers, e.g. the "
                "Atari frame stack) the victim was trained on",
                "victim",
            )
        if not _same_actions(act_space, v.action_space):
            raise SpaceNotSupportedError(
                f"the env acts in {act_space} but {name} in {v.action_space}: pass the env the victim was trained on", "victim"
            )


def _make_env(env: Any, victim: Victim) -> gym.Env[Any, Any]:
    if isinstance(env, str):
        from rad_wrappers.evaluate import make_env

        return make_env(env, observation_space=victim.observation_space)
    if isinstance(env, gym.Env):
        return env
    raise InvalidArgumentError(f"`env` is a {type(env).__name__}: pass a gymnasium Env or a registered env id", "env")


class AdversaryEnv(gym.Env[np.ndarray, Any], gym.utils.RecordConstructorArgs):
    """The victim plays ``env`` frozen; the agent of this env is the adversary perturbing its observations.

    Per step ``t``: the adversary sees the true raw observation ``s_t`` and acts; the victim sees
    ``z_t = map(s_t, action) ∈ N(s_t)`` and takes its deterministic action ``victim.act(z_t)``; the env
    steps on it; the adversary receives ``−r_t``. The victim of an episode is drawn at reset (from
    ``victim`` when it is a sequence, with ``weights``).

    Kinds (see :mod:`rad_wrappers.attacks.policy`): ``"neighbourhood"`` (``Discrete(k)``: an index into
    ``k`` fixed offsets of the ball, the paper's WC adversary), ``"continuous"`` (``Box(−1, 1, (D,))``,
    ``D`` the flat observation size: SA-PPO's optimal attack, ``z = Π(s + eps·a)``) and ``"director"``
    (``Box(−1, 1, (A,))``, ``A`` the victim's action dimension or number of actions: PA-AD's director,
    a gradient step finds ``z``).

    Args:
        env: the task (a gymnasium Env, or an env id made with :func:`rad_wrappers.evaluate.make_env`,
            which applies the Atari preprocessing the victim's observation space asks for).
        victim: a :class:`~rad_wrappers.victims.Victim`, or a sequence of them (a mixture).
        kind: ``"neighbourhood"``, ``"continuous"`` or ``"director"`` (``"index"``, ``"delta"`` are aliases).
        eps: the attack radius in the victim's policy space ([0, 1] units for uint8 images); ``None``:
            ``radius_scale × victim_eps``.
        victim_eps: the eps the victim was trained against (appendix C sets the WC radius to 1.2 × it).
        radius_scale: the factor on ``victim_eps`` when ``eps`` is ``None``.
        norm: ``"linf"`` or ``"l2"``.
        k: the number of candidates of ``"neighbourhood"``.
        sample_mode: ``"sign"`` (corners of the ball, the default) or ``"uniform"`` offsets.
        weights: one weight per victim of a mixture (normalised); ``None``: uniform.
        director_steps: gradient steps of ``"director"`` (1 = FGSM).
        include_centre: make candidate 0 the clean observation (``"neighbourhood"``).
        offset_seed: the seed of the fixed offsets; ``None`` derives it from ``seed``.
        seed: the seed of the first episode when ``reset`` gets none; ``None`` draws one.

    ``reset(seed=s)`` reseeds the env, the victim draw and the victims' own streams (a
    :class:`~rad_wrappers.victims.RandomVictim`'s), so the same seed gives the same episode. The
    offsets never change. ``info`` of every step holds ``"env_reward"``, ``"victim_action"``,
    ``"victim_index"``, ``"perturbation_norm"`` (``‖z − s‖`` in eps units of the policy space),
    ``"victim_obs"`` (the raw ``z``) and ``"env_info"``; ``reset``'s holds ``"victim_index"`` and ``"env_info"``.

    Example:
        >>> import gymnasium as gym, numpy as np
        >>> from rad_wrappers.adversary import AdversaryEnv
        >>> from rad_wrappers.victims import RandomVictim
        >>> base = gym.make("CartPole-v1")
        >>> victim = RandomVictim(base.observation_space, base.action_space, seed=0)
        >>> env = AdversaryEnv(base, victim, "neighbourhood", eps=0.05, k=4, seed=0)
        >>> env.action_space
        Discrete(4)
        >>> obs, info = env.reset(seed=1)
        >>> obs, reward, terminated, truncated, info = env.step(2)
        >>> reward == -info["env_reward"], info["perturbation_norm"] <= 0.05 + 1e-6
        (True, True)
    """

    def __init__(
        self,
        env: gym.Env[Any, Any] | str,
        victim: Victim | Sequence[Victim],
        kind: str = "neighbourhood",
        eps: float | np.ndarray | None = None,
        *,
        victim_eps: float | None = None,
        radius_scale: float = 1.2,
        norm: str = "linf",
        k: int = 10,
        sample_mode: str = "sign",
        weights: Sequence[float] | np.ndarray | None = None,
        director_steps: int = 1,
        include_centre: bool = False,
        offset_seed: int | None = None,
        seed: int | None = None,
    ) -> None:
        kind = canonical_kind(kind)
        seed = resolve_seed(seed)
        offset_seed = derive_seed(seed, 3) if offset_seed is None else resolve_seed(offset_seed, "offset_seed")
        gym.utils.RecordConstructorArgs.__init__(
            self, _disable_deepcopy=True, env=env, victim=victim, kind=kind, eps=eps, victim_eps=victim_eps,
            radius_scale=radius_scale, norm=norm, k=k, sample_mode=sample_mode, weights=weights,
            director_steps=director_steps, include_centre=include_centre, offset_seed=offset_seed, seed=seed,
        )  # fmt: skip
        self.victims = _check_victims(victim)
        self.weights = check_weights(weights, len(self.victims))
        self.eps = self._resolve_eps(eps, victim_eps, radius_scale)
        self.victim_eps = None if victim_eps is None else check_radius(victim_eps, "victim_eps")
        self.radius_scale = float(radius_scale)
        self.kind = kind
        self.seed = seed
        self.env_id = env if isinstance(env, str) else None
        self.env = _make_env(env, self.victims[0])
        _check_spaces(self.env, self.victims)
        self.maps = [
            AdversaryMap(
                self.eps, kind, norm, k=k, sample_mode=sample_mode, include_centre=include_centre, offset_seed=offset_seed,
                director_steps=director_steps, seed=derive_seed(seed, 4),
            )
            for _ in self.victims
        ]  # fmt: skip
        first = self.maps[0]
        self.norm, self.k, self.sample_mode, self.include_centre = first.norm, first.k, first.sample_mode, first.include_centre
        self.director_steps, self.offset_seed = first.director_steps, first.offset_seed
        self.observation_space = self.env.observation_space
        self.action_space = self._action_space()
        self.metadata = dict(getattr(self.env, "metadata", {}))
        self.render_mode = getattr(self.env, "render_mode", None)
        self.victim_index = 0
        self._obs: np.ndarray | None = None
        self._started = False

    @staticmethod
    def _resolve_eps(eps: Any, victim_eps: Any, radius_scale: Any) -> np.ndarray:
        check_real(radius_scale, "radius_scale", 0.0, low_open=True, meaning="the factor on victim_eps")
        if eps is not None:
            return check_radius(eps, "eps")
        if victim_eps is None:
            raise InvalidArgumentError(
                "`eps` and `victim_eps` are both None: pass the attack radius eps, or the victim's training eps "
                "(then eps = radius_scale × victim_eps, 1.2 × as in appendix C)",
                "eps",
            )
        return check_radius(victim_eps, "victim_eps") * float(radius_scale)

    def _action_space(self) -> spaces.Space[Any]:
        if self.kind == "neighbourhood":
            return spaces.Discrete(self.k)
        width = int(np.prod(self.observation_space.shape)) if self.kind == "continuous" else action_width(self.victims[0])  # type: ignore[arg-type]
        return spaces.Box(-1.0, 1.0, shape=(width,), dtype=np.float32)

    @property
    def victim(self) -> Victim:
        """The victim of the current episode."""
        return self.victims[self.victim_index]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode: draws its victim, resets the env. The first reset without a seed uses ``seed``."""
        if seed is None and not self._started:
            seed = self.seed
        self._started = True
        super().reset(seed=seed)
        if seed is not None:
            for i, v in enumerate(self.victims):
                reseed = getattr(v, "reseed", None)
                if callable(reseed):
                    reseed(derive_seed(seed, _VICTIM_TAG, i))
        if len(self.victims) > 1:
            self.victim_index = int(self.np_random.choice(len(self.victims), p=self.weights))
        obs, env_info = self.env.reset(seed=seed, options=options)
        self._obs = obs
        return obs, {"victim_index": self.victim_index, "env_info": env_info}

    def perturb(self, obs: np.ndarray, action: Any) -> np.ndarray:
        """The raw observation the current victim sees when the adversary takes ``action`` at ``obs``."""
        return self.maps[self.victim_index].apply(self.victim, obs, np.asarray(action)[None])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset before step")
        victim = self.victim
        clean = self._obs
        z = self.perturb(clean, action)
        victim_action = victim.act(z)[0]
        env_action = int(victim_action) if victim.discrete else victim_action
        obs, reward, terminated, truncated, env_info = self.env.step(env_action)
        self._obs = obs
        info = {
            "env_reward": float(reward),
            "victim_action": victim_action,
            "victim_index": self.victim_index,
            "perturbation_norm": self._norm_of(victim, clean, z),
            "victim_obs": z,
            "env_info": env_info,
        }
        return obs, -float(reward), bool(terminated), bool(truncated), info

    def _norm_of(self, victim: Victim, clean: np.ndarray, z: np.ndarray) -> float:
        d = (victim.to_policy_space(z) - victim.to_policy_space(clean)).reshape(-1) / victim.unit
        return float(np.abs(d).max() if self.norm == "linf" else np.linalg.norm(d))

    def describe(self) -> dict[str, Any]:
        """The JSON-able parameters of the perturbation map (what :meth:`PolicyAttack.load` rebuilds) and of the setting."""
        out = self.maps[0].describe()
        out.update(
            {
                "victim_eps": None if self.victim_eps is None else _jsonable(self.victim_eps),
                "radius_scale": self.radius_scale,
                "env": self.env_id,
                "n_victims": len(self.victims),
                "weights": self.weights.tolist(),
                "obs_shape": list(self.observation_space.shape or ()),
                "action_space": str(self.action_space),
            }
        )
        return out

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
        super().close()


def _jsonable(value: np.ndarray) -> float | list[float]:
    flat = np.asarray(value, dtype=np.float64).reshape(-1)
    return float(flat[0]) if flat.size == 1 else [float(x) for x in flat]


def write_description(path: str | os.PathLike[str], description: dict[str, Any], algo: str) -> str:
    """Writes ``adversary.json`` (``description`` plus ``"algo"``) atomically; returns its path.

    Args:
        path: the adversary's folder, or its ``.zip`` (the file goes beside it).
        description: :meth:`AdversaryEnv.describe`.
        algo: the SB3 algorithm, e.g. ``"dqn"`` or ``"ppo"``.
    """
    if not isinstance(description, dict) or "kind" not in description or "eps" not in description:
        raise InvalidArgumentError("`description` must be AdversaryEnv.describe()'s dict (with 'kind' and 'eps')", "description")
    if not isinstance(algo, str) or not algo:
        raise InvalidArgumentError(f"`algo` must be the SB3 algorithm's name, e.g. 'dqn', got {algo!r}", "algo")
    folder = os.fspath(path)
    if folder.endswith(".zip") or (os.path.exists(folder) and not os.path.isdir(folder)):
        folder = os.path.dirname(os.path.abspath(folder))
    target = os.path.join(folder, DESCRIPTION_FILE)
    atomic_write_json(target, {**description, "algo": algo.lower()})
    return target


if ADVERSARY_ID not in gym.registry:
    gym.register(id=ADVERSARY_ID, entry_point="rad_wrappers.adversary:AdversaryEnv")
