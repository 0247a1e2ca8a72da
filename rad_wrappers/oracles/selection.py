"""Choosing a reward oracle for an env."""

from __future__ import annotations

from typing import Any

from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.oracles.callable import CallableOracle
from rad_wrappers.oracles.dmc import DmcReward
from rad_wrappers.oracles.dmc_simulation import DmcSimulationReward
from rad_wrappers.oracles.highway import HighwayReward
from rad_wrappers.oracles.highway_simulation import HighwaySimulationReward
from rad_wrappers.oracles.learned import LearnedRewardModel
from rad_wrappers.oracles.mujoco import MujocoLocomotionReward
from rad_wrappers.oracles.simulation import MujocoSimulationReward
from rad_wrappers.validation import check_choice

__all__ = ["DEFAULT_PREFER", "for_env"]

_SIMULATION: tuple[Any, ...] = (MujocoSimulationReward, HighwaySimulationReward, DmcSimulationReward)
_ANALYTIC: tuple[Any, ...] = (MujocoLocomotionReward, HighwayReward, DmcReward)
_PREFER = ("simulation", "analytic")
#: ``for_env``'s default ``prefer``: what a recipe without an ``oracle`` entry trains with (``rad bench``
#: writes it into such a cell's recipe, so a cell trained under an older default is not reused).
DEFAULT_PREFER = "simulation"


def for_env(env: Any, prefer: str = DEFAULT_PREFER, **kwargs: Any) -> RewardOracle:
    """The exact, simulation or analytic reward oracle where one exists for ``env``, a :class:`LearnedRewardModel` otherwise.

    The candidates, in order: the env's own exact ``reward_of(observations, actions)`` when its
    unwrapped core has one (such as :class:`~rad_wrappers.envs.RiskyPathEnv`), as an exact
    :class:`CallableOracle`; with ``prefer="simulation"`` (the default)
    :class:`~rad_wrappers.oracles.simulation.MujocoSimulationReward` (the v5 MuJoCo envs: one
    simulated env step per neighbour, correlation ≥ 0.986 with the env reward, but ~7× a bare
    Hopper step at K = 10, see docs/oracles-mujoco.md) and
    :class:`~rad_wrappers.oracles.HighwaySimulationReward` (highway-env and its twin: one policy
    step of the scene each neighbour describes, see docs/oracles-highway.md) and
    :class:`~rad_wrappers.oracles.DmcSimulationReward` (dm-control's walker, cheetah, hopper and
    cartpole tasks: one simulated control step, see docs/oracles-dmc.md); then :class:`MujocoLocomotionReward`, :class:`HighwayReward`, then
    :class:`DmcReward` (dm-control's walker, cheetah, hopper and cartpole tasks), the first whose
    ``supports(env)`` says yes built as ``cls(env)``. Otherwise the learned model is built for the
    env's observation and action spaces (a vector env's single-member spaces; other dm-control
    tasks, such as ``dm_control/finger-spin-v0``, get it over their flattened Dict observation).

    Args:
        env: a gymnasium ``Env`` (possibly wrapped) or ``VectorEnv``.
        prefer: ``"simulation"`` tries the simulation oracle first; ``"analytic"`` skips it (the fast
            option: the analytic oracles run in Rust, fused with the sampling).
        **kwargs: arguments of :class:`LearnedRewardModel` (``hidden``, ``lr``, ``seed``, ...);
            they configure the learned fallback only, and are ignored when an analytic oracle is chosen.

    Returns:
        The oracle; check ``oracle.exact`` and, for the learned model, ``oracle.is_fitted``.

    Example:
        >>> import gymnasium as gym
        >>> from rad_wrappers.oracles import for_env
        >>> env = gym.make("CartPole-v1")
        >>> oracle = for_env(env, seed=0)
        >>> type(oracle).__name__, oracle.is_fitted
        ('LearnedRewardModel', False)
    """
    check_choice(prefer, "prefer", _PREFER)
    reward_of = getattr(getattr(env, "unwrapped", None), "reward_of", None)
    if callable(reward_of):
        return CallableOracle(reward_of, exact=True)
    candidates = (_SIMULATION if prefer == "simulation" else ()) + _ANALYTIC
    for cls in candidates:
        supports = getattr(cls, "supports", None)
        if supports is not None and supports(env):
            return cls(env)
    obs_space, act_space = _spaces(env, "observation_space"), _spaces(env, "action_space")
    if obs_space is None or act_space is None:
        raise InvalidArgumentError(
            f"`env` is a {type(env).__name__} without observation_space/action_space: pass a gymnasium Env or VectorEnv",
            "env",
        )
    return LearnedRewardModel(obs_space, act_space, **kwargs)


def _spaces(env: Any, name: str) -> Any:
    """``env.single_<name>`` for a vector env, ``env.<name>`` otherwise (``None`` when absent)."""
    single = getattr(env, f"single_{name}", None)
    return single if single is not None else getattr(env, name, None)
