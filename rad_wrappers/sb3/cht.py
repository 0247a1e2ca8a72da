"""RAD-CHT: agent and adversary levels trained against each other (section 4.4 of the paper).

Cognitive Hierarchy Theory: a level-``k`` player best-responds to a mixture of the levels below
it, ``0..k−1``, weighted by the Poisson distribution with ``λ = k − 1`` truncated to those levels
and renormalised (:func:`level_weights`, computed by the Rust core).

- Level 0 is a uniformly random agent (:class:`~rad_wrappers.victims.RandomVictim`) and a random
  adversary (:class:`~rad_wrappers.attacks.RandomAttack`, a uniform draw in the eps-ball).
- The level-``k`` agent minimises the level-``k`` CCER against adversaries ``0..k−1``: one
  adversary level is drawn per episode with :func:`level_weights`, it perturbs every observation,
  and the per-step regret is ``R(z_t, a_t) − R(s_t, a_t)``, the reward of the perturbed observation
  the agent acted on minus that of the true state (:class:`LevelRegret`). In expectation over the
  per-episode draws this is the paper's mixture. RAD-DRN learns it as its reward, RAD-PPO as its
  CCER signal next to the task reward.
- The level-``k`` adversary maximises damage (minimises the victims' env return) against agents
  ``0..k−1``, one drawn per episode with the same weights
  (:class:`~rad_wrappers.adversary.AdversaryEnv` with a victim mixture).
- The final agent is level ``L``'s. :class:`CHT` runs the hierarchy with atomic, resumable
  checkpoints and ends with the cross-play matrix of every agent level against every adversary
  level. See docs/cht.md.
"""

from __future__ import annotations

import gc
import json
import math
import numbers
import os
import pathlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from rad_wrappers import _core
from rad_wrappers._io import atomic_write, atomic_write_json, atomic_write_text
from rad_wrappers.adversary import AdversaryEnv, check_weights, write_description
from rad_wrappers.attacks.base import Attack, derive_seed
from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, bind_scene_oracle, scene_before_step
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.validation import check_int, check_real
from rad_wrappers.victims import RandomVictim

__all__ = ["level_weights", "default_oracle", "LevelRegret", "CHT", "CHTConfig", "AGENTS", "KINDS", "DEFAULT_KIND"]

#: The agents RAD-CHT trains: RAD-DRN (discrete actions) and RAD-PPO.
AGENTS = ("rad-drn", "rad-ppo")
#: The adversary kinds CHT trains (``"director"`` needs the live agent's gradients, see :class:`LevelRegret`).
KINDS = ("neighbourhood", "continuous")
#: The adversary kind of each agent when none is given: a DQN over neighbours, a PPO perturbation.
DEFAULT_KIND = {"rad-drn": "neighbourhood", "rad-ppo": "continuous"}
_OUTPUTS = ("regret", "info")
_STATE_VERSION = 1
# SB3 and numpy's legacy seeding take seeds below 2**32.
_SEED_MOD = 2**31


def level_weights(k: int) -> np.ndarray:
    """The weights over levels ``0..k−1`` of a level-``k`` player: Poisson(``λ = k − 1``), truncated, renormalised.

    Computed in log space by the Rust core (:func:`rad_wrappers._core.poisson_level_weights`);
    ``1 <= k <= 1000``.

    Example:
        >>> from rad_wrappers.sb3.cht import level_weights
        >>> [round(float(w), 3) for w in level_weights(4)]
        [0.077, 0.231, 0.346, 0.346]
    """
    k = check_int(k, "k", 1, meaning="a level")  # the upper bound is the Rust core's
    return np.asarray(_core.poisson_level_weights(k), dtype=np.float64)


def default_oracle(env: gym.Env[Any, Any], seed: int | None = None, **kwargs: Any) -> RewardOracle:
    """The reward oracle CHT scores ``R(z, a)`` and ``R(s, a)`` with.

    An env whose unwrapped core has an exact ``reward_of(observations, actions)`` (such as
    :class:`~rad_wrappers.envs.RiskyPathEnv`) gets it as an exact
    :class:`~rad_wrappers.oracles.CallableOracle`; otherwise :func:`rad_wrappers.oracles.for_env`
    (the simulation or analytic MuJoCo and highway oracles, the analytic dm-control ones, else a learned
    reward model; ``kwargs`` configure it: ``prefer`` and the learned model's arguments).
    """
    from rad_wrappers.oracles import for_env

    if seed is not None:
        kwargs.setdefault("seed", seed)
    return for_env(env, **kwargs)


def _check_weights(weights: Any, n: int) -> np.ndarray:
    return level_weights(n) if weights is None else check_weights(weights, n, "adversary")


class LevelRegret(gym.Wrapper[np.ndarray, Any, np.ndarray, Any], gym.utils.RecordConstructorArgs):
    """The level-``k`` agent's env: a mixture of adversaries perturbs every observation; the reward is the CCER.

    At each reset one adversary is drawn with ``weights`` (from a private generator: seeded by
    ``seed``, restarted from ``(seed, s)`` by ``reset(seed=s)``). Every observation ``s_t`` the env
    returns is perturbed by it into ``z_t`` (inside the eps-ball and the bounds) before the agent
    sees it. After the agent acts ``a_t`` on ``z_t``, the step's regret is

        ``ccer_regret = R(z_t, a_t) − R(s_t, a_t)``

    with the reward oracle ``R`` scoring both terms (so an approximate oracle's error cancels to
    first order; an exact one gives ``R(s_t, a_t)`` = the env's reward). It is negative where the
    perturbation pointed the agent at a worse-looking state than the true one.

    The adversaries perturb through a :class:`~rad_wrappers.victims.RandomVictim` *threat carrier*
    built for the env's spaces: the neighbourhood and continuous maps need only the spaces and the
    policy space, which is the raw observation space (CHT uses no VecNormalize). The director
    kind steers the victim's own gradient, which a carrier does not have, so it is refused.

    Args:
        env: the task (put ``Monitor`` beneath this wrapper so logged returns are the task's).
        adversaries: one entry per level: ``None`` (a :class:`~rad_wrappers.attacks.RandomAttack`
            with radius ``eps``, level 0), an :class:`~rad_wrappers.attacks.Attack`, or the path of
            a trained adversary's ``.zip`` (:meth:`~rad_wrappers.attacks.PolicyAttack.load`, which
            reads the ``adversary.json`` beside it).
        weights: one per adversary (normalised); ``None``: :func:`level_weights` of their number.
        oracle: a :class:`~rad_wrappers.oracles.RewardOracle`, a callable ``(obs, actions) -> rewards``,
            or ``"auto"`` (:func:`default_oracle`).
        eps: the radius of the random (``None``) entries, in observation units.
        output: ``"regret"``: the reward is ``ccer_regret`` (what :class:`~rad_wrappers.sb3.RadDRN`
            learns, with ``require_regret_env=False``); ``"info"``: the reward stays the env's and
            the regret travels in ``info`` (what :class:`~rad_wrappers.sb3.RadPPO` reads).
        seed: the seed of the level draws and of the random adversaries; ``None`` draws one.
        update_oracle: feed the true transitions ``(s_t, a_t, r_t)`` to a non-exact oracle's
            ``update`` (a learned reward model fits on them).

    ``info`` of every step: ``"env_reward"``, ``"ccer_regret"``, ``"adversary_level"`` (the index of
    this episode's adversary) and ``"true_obs"`` (the unperturbed ``s_{t+1}`` behind the returned
    observation); ``reset``'s has ``"adversary_level"`` and ``"true_obs"``.

    Example:
        >>> import gymnasium as gym
        >>> import rad_wrappers.envs  # registers rad/RiskyPath-v0
        >>> from rad_wrappers.sb3.cht import LevelRegret
        >>> env = LevelRegret(gym.make("rad/RiskyPath-v0"), [None], eps=0.75, seed=0)
        >>> z, info = env.reset(seed=0)
        >>> bool(abs(z - info["true_obs"]).max() <= 0.75), info["adversary_level"]
        (True, 0)
        >>> z, regret, *_, info = env.step(1)
        >>> regret == info["ccer_regret"]
        True
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        adversaries: Sequence[Attack | str | os.PathLike[str] | None],
        weights: Sequence[float] | np.ndarray | None = None,
        oracle: Any = "auto",
        eps: float | None = None,
        output: str = "regret",
        seed: int | None = None,
        update_oracle: bool = True,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, _disable_deepcopy=True, adversaries=adversaries, weights=weights, oracle=oracle, eps=eps,
            output=output, seed=seed, update_oracle=update_oracle,
        )  # fmt: skip
        gym.Wrapper.__init__(self, env)
        if output not in _OUTPUTS:
            raise UnknownChoiceError(f"unknown output {output!r}: choose one of {_OUTPUTS}", "output")
        if isinstance(adversaries, (str, os.PathLike)) or not isinstance(adversaries, Sequence) or len(adversaries) == 0:
            raise InvalidArgumentError(
                f"`adversaries` must be a non-empty list (one entry per level: None, an Attack or an adversary .zip), got {adversaries!r}",
                "adversaries",
            )
        self.output = output
        self.seed = seed
        self.update_oracle = bool(update_oracle)
        self.weights = _check_weights(weights, len(adversaries))
        self.carrier = RandomVictim(env.observation_space, env.action_space, seed=derive_seed(seed, 1))
        self.attacks = [self._attack(a, eps, i) for i, a in enumerate(adversaries)]
        if isinstance(oracle, str):
            if oracle != "auto":
                raise UnknownChoiceError(f"unknown oracle {oracle!r}: pass a RewardOracle, a callable, or 'auto'", "oracle")
            oracle = default_oracle(env, seed=derive_seed(seed, 2) % _SEED_MOD)
        if not callable(oracle):
            raise InvalidArgumentError(
                f"`oracle` must be a RewardOracle, a callable (obs, actions) -> rewards, or 'auto', got {type(oracle).__name__}", "oracle"
            )
        if not isinstance(oracle, RewardOracle):
            from rad_wrappers.oracles import CallableOracle

            oracle = CallableOracle(oracle)
        self.oracle: RewardOracle = oracle
        bind_scene_oracle(oracle, env)
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0]))
        self.level = 0
        self._true: np.ndarray | None = None
        self._seen: np.ndarray | None = None

    def _attack(self, entry: Any, eps: Any, index: int) -> Attack:
        from rad_wrappers.attacks import PolicyAttack, RandomAttack

        if entry is None:
            if eps is None:
                raise InvalidArgumentError(f"`adversaries[{index}]` is None (random) but `eps` is None: pass the radius eps", "eps")
            return RandomAttack(eps, seed=derive_seed(self.seed, 3, index))
        if isinstance(entry, (str, os.PathLike)):
            entry = PolicyAttack.load(entry)
        if not isinstance(entry, Attack):
            raise InvalidArgumentError(
                f"`adversaries[{index}]` is a {type(entry).__name__}: pass None (random), an Attack, or an adversary .zip", "adversaries"
            )
        if getattr(entry, "kind", None) == "director":
            raise SpaceNotSupportedError(
                f"`adversaries[{index}]` is a director adversary: it steers the victim's own gradient, which LevelRegret's "
                "RandomVictim carrier does not have; use a neighbourhood or continuous adversary",
                "adversaries",
            )
        return entry

    @property
    def true_obs(self) -> np.ndarray | None:
        """The unperturbed observation behind the last one returned."""
        return self._true

    def _perturb(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.attacks[self.level].perturb(self.carrier, obs))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets the env, draws the episode's adversary and returns the perturbed first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, 1, int(seed)]))
            for i, attack in enumerate(self.attacks):
                attack.reseed(derive_seed(self.seed, 4, int(seed) % _SEED_MOD, i))
        self.level = int(self._rng.choice(len(self.attacks), p=self.weights))
        self._true = np.asarray(obs)
        self._seen = self._perturb(self._true)
        info = dict(info)
        info["adversary_level"] = self.level
        info["true_obs"] = self._true
        return self._seen, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steps the env on the agent's action; the reward (or ``info``) carries the regret."""
        if self._true is None or self._seen is None:
            raise gym.error.ResetNeeded("call reset() before step() on a LevelRegret env")
        s, z = self._true, self._seen
        scene = scene_before_step(self.oracle, self.env, s[None])  # the true observation: the scene's reference
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
            reward = float(reward)
            a = np.asarray(action)[None]
            scored = self.oracle(np.stack([z, s]), np.concatenate([a, a]))
        finally:
            if scene:
                self.oracle.after_step()
        regret = float(scored[0] - scored[1])
        if self.update_oracle and not getattr(self.oracle, "exact", False):
            self.oracle.update(s[None], a, np.asarray([reward]))
        self._true = np.asarray(obs)
        self._seen = self._perturb(self._true)
        info = dict(info)
        info[ENV_REWARD] = reward
        info[CCER_REGRET] = regret
        info["adversary_level"] = self.level
        info["true_obs"] = self._true
        out = regret if self.output == "regret" else reward
        return self._seen, out, bool(terminated), bool(truncated), info


# -- the driver -----------------------------------------------------------------------


@dataclass
class CHTConfig:
    """A CHT run's resolved configuration, kept in ``state.json``; a resumed run must match it."""

    env: str
    agent: str
    levels: int
    eps: float
    kind: str
    agent_timesteps: int
    adversary_timesteps: int
    episodes: int
    seed: int
    agent_overrides: list[str] = field(default_factory=list)
    adversary_overrides: list[str] = field(default_factory=list)


_FALLBACK_ADVERSARY = {
    "neighbourhood": {
        "algo": "dqn", "policy": "MlpPolicy", "n_envs": 1, "timesteps": 10_000,
        "env": {"k": 10, "norm": "linf", "sample_mode": "sign"},
        "kwargs": {"learning_rate": 1e-3, "buffer_size": 10_000, "learning_starts": 500, "batch_size": 64, "train_freq": 1,
                   "target_update_interval": 250, "exploration_fraction": 0.3, "exploration_final_eps": 0.05,
                   "policy_kwargs": {"net_arch": [64]}},
    },
    "continuous": {
        "algo": "ppo", "policy": "MlpPolicy", "n_envs": 1, "timesteps": 50_000, "env": {"norm": "linf"},
        "kwargs": {"n_steps": 2048, "batch_size": 64, "learning_rate": 3e-3, "clip_range": 0.2, "policy_kwargs": {"net_arch": [64, 64]}},
    },
}  # fmt: skip
# AdversaryEnv options a CHT adversary takes from its recipe (the radius is CHT's eps, not radius_scale × it).
_ADV_ENV_KEYS = ("norm", "k", "sample_mode")


# The leading seed tag of each purpose: no two purposes can derive the same seed.
_TAG_AGENT, _TAG_ADVERSARY, _TAG_RANDOM_VICTIM, _TAG_CROSSPLAY, _TAG_CROSSPLAY_AGENT, _TAG_EPISODE = 1, 2, 3, 4, 5, 6


def _seed_of(seed: int, *tags: int) -> int:
    return derive_seed(seed, *tags) % _SEED_MOD


def _option(name: str) -> str:
    return {"agent_overrides": "--set", "adversary_overrides": "--adversary-set"}.get(name, "--" + name.replace("_", "-"))


def _make(env_id: str, purpose: str = "eval") -> gym.Env[Any, Any]:
    """``env_id``'s env from the harness's factory (:func:`rad_wrappers.harness.make_env`)."""
    from rad_wrappers.harness import make_env

    return make_env(env_id, purpose=purpose)


def _monitored(env: gym.Env[Any, Any]) -> Any:
    from stable_baselines3.common.monitor import Monitor

    return lambda: Monitor(env)


def _adversary_recipe(env_id: str, kind: str, overrides: list[str]) -> tuple[dict[str, Any], bool]:
    """``(recipe, from_agents_yaml)``: the ``adversary-<kind>`` section of agents/*.yaml, or CHT's fallback."""
    from rad_wrappers.attack_train import load_adversary_recipe
    from rad_wrappers.train import apply_overrides

    try:
        try:
            return load_adversary_recipe(env_id, kind, overrides=overrides), True
        except InvalidArgumentError as err:
            if err.arg != "kind":  # a broken override or recipe is the user's to fix
                raise
        recipe = json.loads(json.dumps(_FALLBACK_ADVERSARY[kind]))
        return apply_overrides(recipe, overrides), False
    except InvalidArgumentError as err:
        if err.arg != "set":
            raise
        raise InvalidArgumentError(str(err).replace("--set", "--adversary-set"), "adversary-set") from None


class CHT:
    """RAD-CHT: trains agent and adversary levels ``1..levels`` in turn, then the cross-play matrix.

    Level 0 is a random agent and a random adversary. For ``k = 1..levels``: the level-``k`` agent
    trains (from ``agents/<family>.yaml``'s ``agent`` recipe) on :class:`LevelRegret` against
    adversaries ``0..k−1`` mixed by :func:`level_weights` ``(k)``; then the level-``k`` adversary
    trains (the ``adversary-<kind>`` recipe) on :class:`~rad_wrappers.adversary.AdversaryEnv`
    against agents ``0..k−1`` with the same weights, rewarded by the victims' lost env return.
    Everything uses one radius ``eps``, in observation units (no VecNormalize).

    Files under ``out``: ``state.json`` (the configuration and what is finished),
    ``level_<k>/agent.zip``, ``level_<k>/adversary/{final.zip, adversary.json}``, and at the end
    ``crossplay.csv``, ``crossplay.md`` and ``crossplay.png``. Each is written atomically the moment
    it is finished. Running again with the same ``out`` resumes: finished pieces are kept, the first
    unfinished one is trained again from scratch with its own derived seed, so a resumed run ends
    with the same models and numbers as an uninterrupted one (SB3 on CPU, same thread count).
    A different configuration for the same ``out`` is an :class:`~rad_wrappers.error.InvalidArgumentError`
    naming the option.

    Args:
        env_id: the Gymnasium id (a ``rad/`` id, classic control, highway-env, MuJoCo; Atari untested).
        agent: ``"rad-drn"`` or ``"rad-ppo"``.
        levels: ``L >= 1``; the final agent is level ``L``'s.
        out: the run directory.
        eps: the perturbation radius of every adversary; ``None``: the env's ``design_eps`` when it
            has one (RiskyPath), else the agent recipe's ``ccer.eps``.
        adversary_kind: ``"neighbourhood"`` (a DQN over ``k`` neighbours; default for RAD-DRN) or
            ``"continuous"`` (a PPO perturbation; default for RAD-PPO).
        agent_timesteps: training steps of each agent level.
        adversary_timesteps: training steps of each adversary level; ``None``: the recipe's ``timesteps``.
        episodes: seeded episodes per cross-play cell.
        seed: the run's seed; every piece derives its own from it.
        agent_overrides: ``key=value`` overrides of the agent recipe (as ``rad train --set``).
        adversary_overrides: ``key=value`` overrides of the adversary recipe (as ``rad attack-train --set``).
        progress: show a progress bar per training.
        callbacks: extra SB3 callbacks given to every training (``learn(callback=...)``).

    Attributes:
        piece: the piece being trained, e.g. ``("agent", 2)``, or ``None``.
        adversary_recipe_source: ``"agents"`` (agents/*.yaml) or ``"fallback"`` (CHT's own defaults).
    """

    def __init__(
        self,
        env_id: str,
        agent: str = "rad-drn",
        levels: int = 3,
        out: str | os.PathLike[str] = "runs/cht",
        eps: float | None = None,
        adversary_kind: str | None = None,
        agent_timesteps: int = 50_000,
        adversary_timesteps: int | None = None,
        episodes: int = 10,
        seed: int = 0,
        agent_overrides: Sequence[str] | None = None,
        adversary_overrides: Sequence[str] | None = None,
        progress: bool = False,
        callbacks: Sequence[Any] | None = None,
    ) -> None:
        from rad_wrappers.train import load_recipe

        if not isinstance(env_id, str) or not env_id:
            raise InvalidArgumentError(f"`env_id` must be a registered Gymnasium id, got {env_id!r}", "env")
        if agent not in AGENTS:
            raise UnknownChoiceError(f"unknown agent {agent!r}: choose one of {AGENTS}", "agent")
        kind = DEFAULT_KIND[agent] if adversary_kind is None else adversary_kind
        if kind not in KINDS:
            raise UnknownChoiceError(
                f"unknown adversary kind {kind!r}: choose one of {KINDS} (a director adversary needs the live agent's gradients)", "kind"
            )
        levels = check_int(levels, "levels", 1, int(_core.MAX_LEVELS))
        seed = check_int(seed, "seed", 0)
        self.agent_recipe: dict[str, Any] = load_recipe(env_id, agent, overrides=list(agent_overrides or []))
        adversary_recipe, from_yaml = _adversary_recipe(env_id, kind, list(adversary_overrides or []))
        self.adversary_recipe: dict[str, Any] = adversary_recipe
        self.adversary_recipe_source: str = "agents" if from_yaml else "fallback"
        probe = _make(env_id)
        try:
            if agent == "rad-drn" and not isinstance(probe.action_space, gym.spaces.Discrete):
                raise SpaceNotSupportedError(f"{env_id} has {probe.action_space} actions: RAD-DRN needs Discrete ones; use --agent rad-ppo", "agent")
            if eps is None:
                design = getattr(probe.unwrapped, "design_eps", None)
                eps = float(design) if design is not None else float(self.agent_recipe["ccer"]["eps"])
        finally:
            probe.close()
        eps = check_real(eps, "eps", 0.0, low_open=True, meaning="the perturbation radius")
        adv_steps = self.adversary_recipe.get("timesteps", 10_000) if adversary_timesteps is None else adversary_timesteps
        self.config: CHTConfig = CHTConfig(
            env=env_id, agent=agent, levels=levels, eps=float(eps), kind=kind,
            agent_timesteps=check_int(agent_timesteps, "agent_timesteps", 1),
            adversary_timesteps=check_int(adv_steps, "adversary_timesteps", 1), episodes=check_int(episodes, "episodes", 1),
            seed=int(seed), agent_overrides=list(agent_overrides or []), adversary_overrides=list(adversary_overrides or []),
        )  # fmt: skip
        self.out: pathlib.Path = pathlib.Path(out)
        self.progress: bool = bool(progress)
        self.callbacks: list[Any] = list(callbacks or [])
        self.piece: tuple[str, int] | None = None
        self.state: dict[str, Any] = {}

    # -- paths and state --------------------------------------------------------------

    def agent_path(self, k: int) -> pathlib.Path:
        """``out/level_<k>/agent.zip`` (``k >= 1``)."""
        return self.out / f"level_{k}" / "agent.zip"

    def adversary_path(self, k: int) -> pathlib.Path:
        """``out/level_<k>/adversary/final.zip`` (``k >= 1``)."""
        return self.out / f"level_{k}" / "adversary" / "final.zip"

    def _load_state(self) -> None:
        path = self.out / "state.json"
        fresh = {"version": _STATE_VERSION, "config": asdict(self.config), "done": [], "crossplay": {}}
        if not path.is_file():
            self.state = fresh
            atomic_write_json(path, self.state)
            return
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise InvalidArgumentError(f"{path} is not a CHT state file ({err}): pass another --out", "out") from None
        old = saved.get("config", {}) if isinstance(saved, dict) else {}
        for name, value in asdict(self.config).items():
            if old.get(name) != value:
                raise InvalidArgumentError(
                    f"{_option(name)} is {value!r} but {self.out} holds a CHT run with {old.get(name)!r}: "
                    f"pass {_option(name)} {old.get(name)!r} to resume it, or another --out",
                    _option(name)[2:],
                )
        self.state = saved
        self.state.setdefault("done", [])
        self.state.setdefault("crossplay", {})

    def _save_state(self) -> None:
        atomic_write_json(self.out / "state.json", self.state)

    def _done(self, name: str, *paths: pathlib.Path) -> bool:
        return name in self.state["done"] and all(p.is_file() for p in paths)

    # -- models -----------------------------------------------------------------------

    def _agent_victim(self, k: int, env: gym.Env[Any, Any], rank: int = 0) -> Any:
        """Agent ``k`` as a victim: a RandomVictim (one per adversary-env member ``rank``) for level 0, the saved model otherwise."""
        from rad_wrappers.evaluate import load_model
        from rad_wrappers.victims import from_sb3

        if k == 0:
            return RandomVictim(env.observation_space, env.action_space, seed=_seed_of(self.config.seed, _TAG_RANDOM_VICTIM, rank))
        return from_sb3(load_model(str(self.agent_path(k)), self.config.agent))

    def _adversary_entry(self, j: int) -> str | None:
        return None if j == 0 else str(self.adversary_path(j))

    def _learn(self, model: Any, timesteps: int) -> None:
        from stable_baselines3.common.callbacks import BaseCallback, CallbackList

        from rad_wrappers.train import Progress

        callbacks: list[BaseCallback] = list(self.callbacks)
        if self.progress:
            callbacks.append(Progress(timesteps))
        model.learn(timesteps, callback=CallbackList(callbacks), progress_bar=False)

    def _train_agent(self, k: int) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from rad_wrappers.harness import algorithms

        cfg, recipe = self.config, self.agent_recipe
        seed = _seed_of(cfg.seed, _TAG_AGENT, k)
        weights = level_weights(k)
        adversaries = [self._adversary_entry(j) for j in range(k)]
        output = "regret" if cfg.agent == "rad-drn" else "info"
        n_envs = int(recipe.get("n_envs", 1)) if cfg.agent == "rad-ppo" else 1

        def member(rank: int) -> Any:
            def thunk() -> gym.Env[Any, Any]:
                env = _make(cfg.env, purpose="train")  # Monitor included
                oracle = default_oracle(env, seed=_seed_of(seed, rank, 2), **recipe.get("oracle", {}))
                return LevelRegret(env, adversaries, weights, oracle, cfg.eps, output=output, seed=_seed_of(seed, rank, 3))

            return thunk

        venv = DummyVecEnv([member(i) for i in range(n_envs)])
        cls = algorithms()[cfg.agent]
        from rad_wrappers.harness import model_kwargs

        kwargs = model_kwargs(recipe.get("kwargs", {}))  # activation_fn names and lin_<x> schedules made objects
        if cfg.agent == "rad-drn":
            kwargs["require_regret_env"] = False
        model = cls(recipe.get("policy", "MlpPolicy"), venv, seed=seed, verbose=0, device="cpu", **kwargs)
        try:
            self._learn(model, cfg.agent_timesteps)
            atomic_write(self.agent_path(k), lambda tmp: model.save(tmp), ".zip")
        finally:
            venv.close()
            del model
            gc.collect()

    def _train_adversary(self, k: int) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        cfg, recipe = self.config, self.adversary_recipe
        seed = _seed_of(cfg.seed, _TAG_ADVERSARY, k)
        probe = _make(cfg.env)
        algo = str(recipe.get("algo", "dqn"))
        n_envs = int(recipe.get("n_envs", 1)) if algo == "ppo" else 1
        # The trained agents are stateless and shared; each member gets its own random level-0 agent,
        # so one member's seeded resets do not reseed another's stream.
        trained = [self._agent_victim(j, probe) for j in range(1, k)]
        victims = [[self._agent_victim(0, probe, rank), *trained] for rank in range(n_envs)]
        probe.close()
        options = {key: v for key, v in recipe.get("env", {}).items() if key in _ADV_ENV_KEYS}
        envs = [
            AdversaryEnv(_make(cfg.env), victims[rank], kind=cfg.kind, eps=cfg.eps, weights=level_weights(k).tolist(),
                         offset_seed=_seed_of(seed, 4), seed=_seed_of(seed, rank, 3), **options)
            for rank in range(n_envs)
        ]  # fmt: skip
        venv: Any = DummyVecEnv([_monitored(e) for e in envs])
        if recipe.get("normalize_reward"):
            from stable_baselines3.common.vec_env import VecNormalize

            # As rad attack-train: ATLA's reward normalisation, in training only (observations stay raw).
            venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=float(recipe.get("kwargs", {}).get("gamma", 0.99)))
        from rad_wrappers.harness import algo_class, model_kwargs

        cls = algo_class(algo)
        model = cls(recipe.get("policy", "MlpPolicy"), venv, seed=seed, verbose=0, device="cpu", **model_kwargs(recipe.get("kwargs", {})))
        try:
            self._learn(model, cfg.adversary_timesteps)
            path = self.adversary_path(k)
            atomic_write(path, lambda tmp: model.save(tmp), ".zip")
            write_description(path, {**envs[0].describe(), "env": cfg.env, "cht_level": k}, algo)
        finally:
            venv.close()
            del model, victims, trained, envs
            gc.collect()

    # -- cross-play -------------------------------------------------------------------

    def _episodes(self, i: int, j: int) -> list[float]:
        """Env returns of agent ``i`` against adversary ``j`` over the seeded cross-play episodes."""
        from rad_wrappers.evaluate import load_model

        cfg = self.config
        base = _make(cfg.env)
        # The regret is not needed here: a zero oracle spares building (or fitting) a real one.
        env = LevelRegret(base, [self._adversary_entry(j)], [1.0], oracle=lambda o, a: np.zeros(len(o)), eps=cfg.eps,
                          output="info", seed=_seed_of(cfg.seed, _TAG_CROSSPLAY, j), update_oracle=False)  # fmt: skip
        model = None if i == 0 else load_model(str(self.agent_path(i)), cfg.agent)
        # One seed for every column: the random agent ignores what it sees, so row 0 is the same in each.
        random_agent = RandomVictim(base.observation_space, base.action_space, seed=_seed_of(cfg.seed, _TAG_CROSSPLAY_AGENT))
        returns = []
        try:
            for e in range(cfg.episodes):
                obs, _ = env.reset(seed=_seed_of(cfg.seed, _TAG_EPISODE, e))
                total, done = 0.0, False
                while not done:
                    if model is None:
                        action = random_agent.act(np.asarray(obs)[None])[0]
                        action = int(action) if random_agent.discrete else action
                    else:
                        action, _ = model.predict(obs, deterministic=True)
                        action = int(action) if isinstance(base.action_space, gym.spaces.Discrete) else action
                    obs, _, terminated, truncated, info = env.step(action)
                    total += float(info[ENV_REWARD])
                    done = terminated or truncated
                returns.append(total)
        finally:
            env.close()
            del model
            gc.collect()
        return returns

    def crossplay(self) -> np.ndarray:
        """``[L+1, L+1, 2]``: mean and std env return of agent ``i`` (rows) against adversary ``j`` (columns).

        Each cell is computed once and kept in ``state.json``, so a resumed run skips the finished ones.
        """
        n = self.config.levels + 1
        table = np.zeros((n, n, 2))
        for j in range(n):
            for i in range(n):
                key = f"{i},{j}"
                if key not in self.state["crossplay"]:
                    self.piece = ("crossplay", i * n + j)
                    self.state["crossplay"][key] = self._episodes(i, j)
                    self._save_state()
                r = np.asarray(self.state["crossplay"][key], dtype=np.float64)
                table[i, j] = (r.mean(), r.std())
        self.piece = None
        return table

    def _write_crossplay(self, table: np.ndarray) -> dict[str, str]:
        n = table.shape[0]
        rows = ["agent_level,adversary_level,return_mean,return_std,episodes"]
        rows += [f"{i},{j},{float(table[i, j, 0])!r},{float(table[i, j, 1])!r},{self.config.episodes}" for i in range(n) for j in range(n)]
        atomic_write_text(self.out / "crossplay.csv", "\n".join(rows) + "\n")
        atomic_write_text(self.out / "crossplay.md", format_table(table, self.config))
        png = self.out / "crossplay.png"
        atomic_write(png, lambda tmp: _heatmap(table, self.config, tmp), ".png")
        return {"csv": str(self.out / "crossplay.csv"), "md": str(self.out / "crossplay.md"), "png": str(png)}

    # -- the run ----------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Trains every unfinished piece in order, then writes the cross-play matrix; returns a summary.

        The summary holds ``"crossplay"`` (``[L+1][L+1]`` of ``{"mean", "std"}``), ``"files"``,
        ``"final_agent"`` (level L's ``agent.zip``) and ``"trained"`` (the pieces this call trained).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        self._load_state()
        trained = []
        for k in range(1, self.config.levels + 1):
            for name, path, train in (
                (f"agent_{k}", self.agent_path(k), self._train_agent),
                (f"adversary_{k}", self.adversary_path(k), self._train_adversary),
            ):
                if self._done(name, path, *([path.parent / "adversary.json"] if name.startswith("adv") else [])):
                    continue
                self.piece = (name.split("_")[0], k)
                train(k)
                self.state["done"].append(name)
                self._save_state()
                trained.append(name)
        self.piece = None
        table = self.crossplay()
        files = self._write_crossplay(table)
        summary = {
            "config": asdict(self.config),
            "crossplay": [[{"mean": float(table[i, j, 0]), "std": float(table[i, j, 1])} for j in range(table.shape[1])] for i in range(table.shape[0])],
            "files": files,
            "final_agent": str(self.agent_path(self.config.levels)),
            "trained": trained,
            "adversary_recipe": self.adversary_recipe_source,
        }
        self.state["finished"] = True
        self._save_state()
        return summary


def format_table(table: np.ndarray, config: CHTConfig | None = None) -> str:
    """The cross-play matrix as a Markdown table: rows agent levels, columns adversary levels, ``mean ± std``."""
    n = table.shape[0]
    lines = []
    if config is not None:
        lines += [
            f"Cross-play of RAD-CHT on {config.env} ({config.agent}, {config.kind} adversaries, eps {config.eps:g}, "
            f"{config.episodes} episodes per cell, seed {config.seed}): env return, mean ± std; "
            "rows: agent level (0 = random), columns: adversary level (0 = random).",
            "",
        ]
    lines.append("| agent \\ adversary | " + " | ".join(f"A{j}" for j in range(n)) + " |")
    lines.append("|---|" + "---:|" * n)
    for i in range(n):
        lines.append(f"| L{i} | " + " | ".join(f"{table[i, j, 0]:.2f} ± {table[i, j, 1]:.2f}" for j in range(n)) + " |")
    return "\n".join(lines) + "\n"


def _heatmap(table: np.ndarray, config: CHTConfig, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    n = table.shape[0]
    fig = Figure(figsize=(1.2 * n + 2.5, 1.0 * n + 1.8))
    ax = fig.add_subplot()
    im = ax.imshow(table[:, :, 0], cmap="viridis", origin="upper")
    fig.colorbar(im, ax=ax, label="env return (mean)")
    ax.set_xticks(range(n), [f"A{j}" for j in range(n)])
    ax.set_yticks(range(n), [f"L{i}" for i in range(n)])
    ax.set_xlabel("adversary level")
    ax.set_ylabel("agent level")
    ax.set_title(f"RAD-CHT cross-play: {config.env}, {config.agent}")
    mid = float(np.mean(table[:, :, 0]))
    for i in range(n):
        for j in range(n):
            colour = "black" if table[i, j, 0] > mid else "white"
            ax.text(j, i, f"{table[i, j, 0]:.1f}\n±{table[i, j, 1]:.1f}", ha="center", va="center", color=colour, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=100)
