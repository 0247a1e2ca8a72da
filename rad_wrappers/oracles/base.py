"""The reward-oracle interface.

A reward oracle answers ``R(s, a)`` for a batch of states the env is not in:
``oracle(observations [M, ...], actions [M, ...]) -> rewards [M]``. CCER scores
the K neighbours of the observed state with it (section 4.1 of the paper).

Observations come in the env's own shape for Box spaces and flattened
(``gymnasium.spaces.flatten``) for Dict and Tuple spaces.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from rad_wrappers.error import OracleError, ShapeError


class RewardOracle(ABC):
    """Base class of reward oracles.

    Subclasses implement :meth:`rewards`; calling the oracle checks the output's
    shape and finiteness. ``exact`` says whether the oracle reproduces the env's
    reward exactly (see each oracle's docstring for which terms are approximate).
    """

    exact: bool = False
    #: Whether ``R(s, a)`` also reads the env's scene as it stands before the step (what the
    #: observation does not carry, such as the unobserved vehicles of
    #: :class:`~rad_wrappers.oracles.HighwaySimulationReward`). The regret wrappers then bind the
    #: oracle to the env they wrap when it is unbound (``oracle.env is None``: ``bind(env)``) and
    #: call :meth:`before_step` just before each env step and :meth:`after_step` once its regret is computed.
    scene_dependent: bool = False

    def __call__(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` (float64) of ``M`` observation-action pairs."""
        m = _batch_len(observations, "observations")
        if _batch_len(actions, "actions") != m:
            raise OracleError(
                f"`actions` has {_batch_len(actions, 'actions')} rows but `observations` has {m}: "
                "pass one action per observation",
                "actions",
            )
        out = self.rewards(observations, actions)
        return check_rewards(out, m, type(self).__name__)

    @abstractmethod
    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` of ``M`` observation-action pairs (unchecked)."""

    def before_step(self, observations: Any = None) -> None:
        """Called by the regret wrappers just before the env steps, with the batch of observations acted on
        (one per member): a ``scene_dependent`` oracle takes the scene here. No-op by default."""
        return None

    def after_step(self) -> None:
        """Called by the regret wrappers once a step's regret is computed. No-op by default."""
        return None

    def update(self, observations: Any, actions: Any, rewards: np.ndarray) -> None:
        """Observe real transitions ``(s, a, r)``; learned oracles fit on them. No-op by default."""
        return None


class EnvOracle:
    """A mixin for the oracles built from the env they serve (``cls(env)``): :meth:`supports`."""

    @classmethod
    def supports(cls, env: Any) -> bool:
        """Whether ``cls(env)`` would succeed (:func:`~rad_wrappers.oracles.for_env` asks this)."""
        from rad_wrappers.error import InvalidArgumentError

        try:
            cls(env)  # type: ignore[call-arg]
        except (OracleError, InvalidArgumentError):
            return False
        return True


class KernelOracle(RewardOracle):
    """An oracle whose arithmetic lives in a Rust kernel of ``rad_wrappers._core``.

    The kernel is built from plain arguments kept beside it, so copies and pickles
    (``gym.make(env.spec)`` deep-copies wrapper arguments; subprocess vector envs pickle)
    carry the configuration and rebuild the kernel instead of copying the extension object.
    """

    _kernel: Any

    @property
    def kernel(self) -> Any:
        """The Rust kernel (``_core.LocomotionRewardKernel`` or ``_core.HighwayRewardKernel``), read-only.

        :class:`~rad_wrappers.ccer.RegretSignal` hands it to ``_core.ccer_step``, which samples,
        scores and reduces a batch in one Rust call.
        """
        return self._kernel

    def _build_kernel(self, name: str, *args: Any, **kwargs: Any) -> None:
        from rad_wrappers import _core

        self._kernel_spec = (name, args, kwargs)
        self._kernel = getattr(_core, name)(*args, **kwargs)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_kernel", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        name, args, kwargs = self._kernel_spec
        self._build_kernel(name, *args, **kwargs)


class RowKernelOracle(KernelOracle):
    """A :class:`KernelOracle` over rows ``observations [M, obs_dim]`` and ``actions [M, action_dim]`` (float64).

    Subclasses build a kernel with ``obs_dim``, ``action_dim`` and ``rewards(obs, actions)``, and
    name what they serve in ``_served_as`` and how to pass a batch in ``_batch_hint`` (both in the
    shape error).
    """

    _batch_hint = "pass a batch (add a leading axis for a single row)"

    @property
    def _served_as(self) -> str:
        return type(self).__name__

    @property
    def obs_dim(self) -> int:
        """Width of one observation."""
        return int(self._kernel.obs_dim)

    @property
    def action_dim(self) -> int:
        """Width of one action."""
        return int(self._kernel.action_dim)

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` of ``observations [M, obs_dim]`` and ``actions [M, action_dim]``."""
        obs, act = self._inputs(observations, actions)
        return np.asarray(self._kernel.rewards(obs, act))

    def _inputs(self, observations: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(observations, dtype=np.float64)
        act = np.asarray(actions, dtype=np.float64)
        for arg, x, width in (("observations", obs, self.obs_dim), ("actions", act, self.action_dim)):
            if x.ndim != 2:
                raise ShapeError(
                    f"wrong shape for `{arg}`: expected [M, {width}] for {self._served_as}, got {list(x.shape)}: {self._batch_hint}",
                    arg,
                )
        return obs, act


def _batch_len(x: Any, arg: str) -> int:
    try:
        return len(x)
    except TypeError:
        raise OracleError(f"`{arg}` must be a batch (an array with a leading batch axis), got {type(x).__name__}", arg) from None


def check_rewards(out: Any, m: int, who: str) -> np.ndarray:
    """``out`` as a float64 array of shape ``[m]``, or :class:`OracleError` naming ``who``."""
    arr = np.asarray(out, dtype=np.float64)
    if arr.shape != (m,):
        if arr.size == m:
            arr = arr.reshape(m)
        else:
            raise OracleError(
                f"reward oracle {who} returned shape {arr.shape} for {m} observation-action pairs: "
                f"it must return one reward per pair, shape ({m},)",
                "oracle",
            )
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise OracleError(
            f"reward oracle {who} returned a non-finite reward ({arr[bad]}) at row {bad}: "
            "it must return finite rewards",
            "oracle",
        )
    return arr
