"""The CCER regret of a batch, without a wrapper: :func:`regret`.

For a training loop of your own (a CleanRL-style script, a fork of SA-PPO or WocaR) that has the
observations and actions of a rollout in hand and wants their contradictory regret
``R(z, a) − min_{s ∈ N(z)} R(s, a)`` (section 4.1 of the paper) in one call. It runs the same
computation as :class:`~rad_wrappers.CCERReward` (a :class:`~rad_wrappers.ccer.RegretSignal`):
one Rust call samples the ``K`` neighbours of every row (and, for the analytic oracles, scores
and reduces them in the same call), so the numbers are the wrapper's for the same seed.

It takes numpy arrays or torch tensors and gives back the type it was given: torch in, torch
out on the observations' device; numpy in, numpy out.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from gymnasium import spaces

from rad_wrappers.ccer import CCER_REGRET, NEIGHBOUR_REWARD_MIN, OBSERVED_REWARD, RegretSignal
from rad_wrappers.error import DtypeError, OracleError, ShapeError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.validation import check_choice

__all__ = ["regret"]

_SOURCES = ("auto", "env", "oracle")


def _torch_tensor(value: Any) -> bool:
    """Whether ``value`` is a torch tensor (without importing torch for numpy callers)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(value, torch.Tensor)


def _to_numpy(value: Any, arg: str) -> np.ndarray:
    """``value`` (a tensor on any device, an array, a list) as a numpy array."""
    if _torch_tensor(value):
        tensor = value.detach()
        if tensor.dtype.is_floating_point and tensor.dtype not in (_torch().float32, _torch().float64):
            tensor = tensor.float()  # float16 / bfloat16 have no (or no exact) numpy counterpart
        return np.asarray(tensor.cpu().numpy())
    try:
        return np.asarray(value)
    except (TypeError, ValueError):
        raise ShapeError(f"`{arg}` is not an array of one shape: pass a numpy array or a torch tensor", arg) from None


def _torch() -> Any:
    return sys.modules["torch"]


def _space_for(obs: np.ndarray, observation_space: spaces.Space[Any] | None) -> tuple[spaces.Space[Any], np.ndarray]:
    """The space the neighbourhoods are drawn in, and the observations in its dtype.

    Without ``observation_space``: an unbounded Box of one row's shape (float32 or float64 as
    the rows are; 0..255 for uint8 rows)."""
    if observation_space is not None:
        if not isinstance(observation_space, spaces.Box):
            raise SpaceNotSupportedError(
                f"`observation_space` is {observation_space}: regret() takes Box observations as arrays; for Dict/Tuple "
                "observations use rad_wrappers.ccer.RegretSignal (or CCERReward) on the env's space",
                "observation_space",
            )
        if obs.shape[1:] != observation_space.shape:
            raise ShapeError(
                f"`obs` has shape {obs.shape}: pass a batch [N, *{observation_space.shape}] of the space's observations "
                f"(one observation z: z[None])",
                "obs",
            )
        if observation_space.dtype == np.uint8 and obs.dtype != np.uint8:
            raise DtypeError(f"`obs` has dtype {obs.dtype} but the space is uint8: pass the raw uint8 pixels", "obs")
        return observation_space, obs
    if obs.dtype == np.uint8:
        return spaces.Box(0, 255, shape=obs.shape[1:], dtype=np.uint8), obs
    if obs.dtype.kind == "f":
        dtype = np.float64 if obs.dtype == np.float64 else np.float32
        return spaces.Box(-np.inf, np.inf, shape=obs.shape[1:], dtype=dtype), obs.astype(dtype, copy=False)
    raise DtypeError(
        f"`obs` has dtype {obs.dtype}: pass float observations (or raw uint8 pixels); cast integer observations "
        "to float, or pass `observation_space`",
        "obs",
    )


def _batch_len(value: np.ndarray, arg: str, n: int, what: str) -> None:
    if value.ndim == 0 or value.shape[0] != n:
        raise ShapeError(f"`{arg}` has shape {value.shape}: pass {what} per row of `obs` ({n} rows)", arg)


def _resolve_source(reward_source: str, rewards: Any) -> str:
    source = check_choice(reward_source, "reward_source", _SOURCES)
    if rewards is None:
        if source == "env":
            raise ShapeError(
                "`rewards` is None but reward_source='env' takes R(z, a) from it: pass the env's rewards, "
                "or reward_source='oracle'",
                "rewards",
            )
        return "oracle"
    return source


def regret(
    obs: Any,
    actions: Any,
    oracle: Any,
    eps: float | np.ndarray,
    k: int = 10,
    *,
    seed: int | None = None,
    rewards: Any = None,
    norm: str = "linf",
    mode: str = "uniform",
    observation_space: spaces.Space[Any] | None = None,
    reward_source: str = "auto",
    details: bool = False,
) -> Any:
    """The CCER regret ``R(z, a) − min_{s ∈ N(z)} R(s, a)`` of each row of a batch.

    Row ``i`` draws its ``k`` neighbours from stream ``i`` of ``seed``: the numbers are those of
    :meth:`RegretSignal.compute <rad_wrappers.ccer.RegretSignal.compute>` on a signal built with the
    same arguments and seed, so ``regret(z[None], a[None], oracle, eps, k, seed=s, rewards=[r])``
    is the first step's regret of ``CCERReward(env, oracle, eps, k, seed=s)`` (before any seeded
    reset), and row ``i`` is member ``i``'s first regret under ``VectorCCERReward``. Each call
    starts the streams afresh: pass a new seed per call (``seed=args.seed + iteration``) or the
    neighbourhoods repeat.

    Args:
        obs: the ``N`` observations acted on, ``[N, *obs_shape]`` (at least 2-D; numpy array or torch tensor,
            any device); float, or raw uint8 pixels (``eps`` then in [0, 1] units).
        actions: the ``N`` actions (``[N]`` discrete, ``[N, A]`` continuous), as the oracle takes them.
        oracle: a :class:`~rad_wrappers.oracles.RewardOracle` (``rad_wrappers.oracles.for_env(env)``)
            or a callable ``(observations, actions) -> rewards`` on numpy batches.
        eps: the neighbourhood radius (scalar or per feature).
        k: neighbours per row (the paper uses 10).
        seed: seed of the neighbourhood streams (``None``: fresh entropy).
        rewards: the env's rewards ``[N]``; with ``reward_source="auto"`` they are ``R(z, a)`` for
            an exact oracle (as :class:`~rad_wrappers.CCERReward` does); ``None``: the oracle's own.
        norm: ``"linf"`` (the paper's) or ``"l2"``.
        mode: ``"uniform"`` or ``"sign"`` sampling (see :class:`~rad_wrappers.NeighbourhoodSampler`).
        observation_space: the env's observation Box: its bounds clip the neighbourhoods (pass it
            for the wrapper's numbers on a bounded space); ``None``: unbounded (0..255 for uint8).
        reward_source: ``"auto"``, ``"env"`` (``R(z, a)`` is ``rewards``) or ``"oracle"``.
        details: also return the neighbourhood minimum and ``R(z, a)``.

    Returns:
        The regrets ``[N]`` (``>= 0``): a float64 numpy array for numpy ``obs``; for a torch
        ``obs`` a tensor on its device, of its dtype when floating (else torch's default). With
        ``details``, a dict of :data:`~rad_wrappers.CCER_REGRET`, :data:`~rad_wrappers.NEIGHBOUR_REWARD_MIN`
        and :data:`~rad_wrappers.OBSERVED_REWARD`, each of that type.

    Raises:
        ShapeError: ``obs``, ``actions`` or ``rewards`` of mismatched shapes.
        DtypeError: integer observations (other than uint8 pixels).
        OracleError: ``oracle`` neither a RewardOracle nor a callable (``"auto"`` needs an env).
        InvalidArgumentError, UnknownChoiceError: ``eps``, ``k``, ``seed``, ``norm``, ``mode``, ``reward_source``.

    Example:
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: obs.sum(axis=1), exact=True)
        >>> obs = np.zeros((3, 2))
        >>> r = rw.regret(obs, np.zeros(3, dtype=np.int64), oracle, eps=0.1, k=8, seed=0, mode="sign")
        >>> r.shape, bool(np.allclose(r, 0.2))
        ((3,), True)
    """
    if isinstance(oracle, str):
        raise OracleError(
            f"`oracle` is {oracle!r}: regret() has no env to choose an oracle for; pass rad_wrappers.oracles.for_env(env) "
            "or a callable (obs, actions) -> rewards",
            "oracle",
        )
    source = _resolve_source(reward_source, rewards)
    seed = resolve_seed(seed)
    as_torch = _torch_tensor(obs)
    raw = _to_numpy(obs, "obs")
    if raw.ndim < 2 or raw.shape[0] == 0:
        raise ShapeError(
            f"`obs` has shape {raw.shape}: pass a batch [N, *obs_shape] with N >= 1 (one observation z: z[None]; "
            "scalar observations: obs[:, None])",
            "obs",
        )
    space, obs_np = _space_for(raw, observation_space)
    n = obs_np.shape[0]
    acts = _to_numpy(actions, "actions")
    _batch_len(acts, "actions", n, "one action")
    if rewards is None:
        env_rewards = np.zeros(n, dtype=np.float64)
    else:
        env_rewards = _to_numpy(rewards, "rewards").astype(np.float64, copy=False)
        if env_rewards.size != n:
            raise ShapeError(f"`rewards` has shape {env_rewards.shape}: pass one reward per row of `obs` ({n} rows)", "rewards")
    signal = RegretSignal(space, oracle, eps, k, norm, mode, seed, source, update_oracle=False)
    out = signal.compute(obs_np, acts, env_rewards.reshape(n))
    if as_torch:
        torch = _torch()
        dtype = obs.dtype if obs.dtype.is_floating_point else torch.get_default_dtype()
        out = {key: torch.as_tensor(value, dtype=dtype, device=obs.device) for key, value in out.items()}
    if details:
        return {key: out[key] for key in (CCER_REGRET, NEIGHBOUR_REWARD_MIN, OBSERVED_REWARD)}
    return out[CCER_REGRET]
