"""RAD-PPO (section 4.3 of the paper) as a torchrl loss module: ``ClipPPOLoss`` with a CCER critic.

The maths are :class:`~rad_wrappers.sb3.RadPPO`'s. Besides PPO's value critic ``V(z)`` on the env's
reward, a separate **CCER critic** ``δ^π(z)`` is fitted to the per-step regret ``r^δ`` (the
``("next", "ccer_regret")`` that :class:`~rad_wrappers.torchrl.CCERTransform` writes). Both get a GAE
advantage over the same trajectories, and the clipped surrogate runs on

    ``Ã = norm(A) + w · norm(A^CCER)``,  ``A^CCER = −GAE_λ(r^δ, δ)``  (eq. 4)

``norm`` standardising over the minibatch when ``normalize_advantage``; the weight ``w`` ramps linearly
with training progress (:func:`ccer_weight`, set by :meth:`RadPPOLoss.set_progress`).

Usage, per collected batch (trajectories ``[envs, time]``):

.. code-block:: python

    loss.set_progress(collected_frames, total_frames)
    with torch.no_grad():
        data = loss.compute_advantages(data)     # both GAEs, before the batch is shuffled
    for minibatch in ...:
        out = loss(minibatch)
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()

The CCER critic's regression term is ``loss_ccer_critic`` (a ``loss_`` key, so summing the ``loss_``
entries trains it, as the value critic's ``loss_critic``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value import GAE

from rad_wrappers.ccer import CCER_REGRET
from rad_wrappers.error import InvalidArgumentError, UnsupportedConfigError
from rad_wrappers.schedules import ccer_weight
from rad_wrappers.validation import check_int, check_real

__all__ = ["RadPPOLoss", "make_ccer_critic", "ccer_weight", "CCER_VALUE", "CCER_ADVANTAGE", "CCER_VALUE_TARGET"]

#: Key of the CCER critic's ``δ(z)``.
CCER_VALUE = "ccer_value"
#: Key of the regret's GAE ``Â^δ`` (the CCER advantage is its negative).
CCER_ADVANTAGE = "ccer_advantage"
#: Key of the CCER critic's TD(λ) target.
CCER_VALUE_TARGET = "ccer_value_target"


def make_ccer_critic(
    in_features: int,
    in_keys: Sequence[NestedKey] = ("observation",),
    net_arch: Sequence[int] = (64, 64),
    activation: type[nn.Module] = nn.Tanh,
    seed: int | None = None,
) -> ValueOperator:
    """The CCER critic ``δ^π(z)``: a network of its own (regrets are orders of magnitude smaller than returns,
    so a head on the value trunk would learn little), an MLP ``net_arch`` writing ``ccer_value``.

    Args:
        in_features: the observation's size.
        in_keys: the observation keys it reads.
        net_arch: hidden widths (RadPPO's default ``[64, 64]``).
        activation: the hidden activation (RadPPO's: the policy's, SB3's ``Tanh``).
        seed: initialises the weights from a torch stream of their own (the global RNG is left alone).
    """
    in_features = check_int(in_features, "in_features", 1, meaning="the observation's size")
    arch = [check_int(h, "net_arch", 1, meaning="each hidden layer's width") for h in net_arch]
    with torch.random.fork_rng(devices=[]):
        if seed is not None:
            torch.manual_seed(int(np.random.SeedSequence([int(seed), 0xCCE5]).generate_state(1, np.uint32)[0]))
        net = MLP(in_features=in_features, out_features=1, num_cells=arch, activation_class=activation)
    return ValueOperator(net, in_keys=list(in_keys), out_keys=[CCER_VALUE])


def _first_linear_width(module: nn.Module) -> int | None:
    for m in module.modules():
        if isinstance(m, nn.Linear) and not isinstance(m, nn.LazyLinear):
            return int(m.in_features)
    return None


class RadPPOLoss(ClipPPOLoss):  # type: ignore[misc]
    """RAD-PPO's loss: torchrl's ``ClipPPOLoss`` on ``norm(A) + w·norm(A^CCER)``, plus the CCER critic's regression.

    Takes every argument of ``ClipPPOLoss`` (``actor_network``, ``critic_network``, ``clip_epsilon``,
    ``normalize_advantage``, ``entropy_coeff``, ``critic_coeff``, ``loss_critic_type``, ...); the additions:

    Args:
        ccer_critic: the CCER critic, a TensorDict module writing ``ccer_value``; ``None`` builds
            :func:`make_ccer_critic` for the value critic's input keys and width (seeded by ``seed``).
        ccer_weight_max: ``w_max``, the weight at the end of the ramp (0.8, RadPPO's default).
        ccer_weight_ramp: the fraction of training over which ``w`` rises from 0 to ``w_max`` (1.0: all of it).
        ccer_critic_coeff: the weight of ``loss_ccer_critic``.
        seed: seeds the CCER critic built when ``ccer_critic`` is ``None``.

    The regret GAE uses the value estimator's ``gamma`` and ``lmbda`` (``make_value_estimator(gamma=..., lmbda=...)``;
    torchrl's GAE defaults otherwise). Keys (``set_keys``): ``ccer_regret`` (read under ``"next"``),
    ``ccer_value``, ``ccer_advantage``, ``ccer_value_target``. Output adds ``loss_ccer_critic`` (the CCER
    critic's regression on its TD(λ) target, with ``loss_critic_type``; not value-clipped) and ``ccer_weight``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.modules import ProbabilisticActor, ValueOperator
        >>> from rad_wrappers.torchrl import RadPPOLoss
        >>> actor = ProbabilisticActor(TensorDictModule(torch.nn.Linear(3, 2), ["observation"], ["logits"]),
        ...     in_keys=["logits"], distribution_class=torch.distributions.Categorical, return_log_prob=True)
        >>> loss = RadPPOLoss(actor, ValueOperator(torch.nn.Linear(3, 1), in_keys=["observation"]), seed=0)
        >>> loss.set_progress(512, 1024)
        >>> loss.ccer_weight(), [k for k in loss.out_keys if "ccer" in k]
        (0.4, ['loss_ccer_critic', 'ccer_weight'])
    """

    @dataclass
    class _AcceptedKeys(ClipPPOLoss._AcceptedKeys):  # type: ignore[misc]
        """``ClipPPOLoss``'s keys and the regret's: ``ccer_regret`` (under ``"next"``), ``ccer_value``,
        ``ccer_advantage`` and ``ccer_value_target``."""

        ccer_regret: NestedKey = CCER_REGRET
        ccer_value: NestedKey = CCER_VALUE
        ccer_advantage: NestedKey = CCER_ADVANTAGE
        ccer_value_target: NestedKey = CCER_VALUE_TARGET

    default_keys = _AcceptedKeys

    def __init__(
        self,
        actor_network: Any = None,
        critic_network: Any = None,
        *,
        ccer_critic: TensorDictModule | None = None,
        ccer_weight_max: float = 0.8,
        ccer_weight_ramp: float = 1.0,
        ccer_critic_coeff: float = 1.0,
        seed: int | None = None,
        **kwargs: Any,
    ) -> None:
        if critic_network is None:
            raise InvalidArgumentError("RadPPOLoss needs the value critic `critic_network` (PPO's V(z))", "critic_network")
        w_max = check_real(ccer_weight_max, "ccer_weight_max", 0.0, meaning="the final weight of the CCER advantage")
        ramp = check_real(ccer_weight_ramp, "ccer_weight_ramp", 0.0, 1.0, meaning="a fraction of training")
        coeff = check_real(ccer_critic_coeff, "ccer_critic_coeff", 0.0, meaning="the weight of the CCER critic's loss")
        if ccer_critic is None:
            width = _first_linear_width(critic_network)
            if width is None:
                raise InvalidArgumentError(
                    "RadPPOLoss builds the CCER critic from the value critic's input width, but the value critic has "
                    "no (non-lazy) Linear layer: pass ccer_critic=rad_wrappers.torchrl.make_ccer_critic(obs_dim, in_keys)",
                    "ccer_critic",
                )
            ccer_critic = make_ccer_critic(width, critic_network.in_keys, seed=seed)
        super().__init__(actor_network, critic_network, **kwargs)
        self.ccer_critic = ccer_critic
        self.ccer_weight_max, self.ccer_weight_ramp, self.ccer_critic_coeff = w_max, ramp, coeff
        self.elapsed = 0.0
        self._ccer_estimator: GAE | None = None

    # ---------------------------------------------------------------- the weight ramp

    def set_progress(self, frames: int, total_frames: int) -> None:
        """Tell the loss how far training is: ``elapsed = frames / total_frames`` (call it after each collected batch,
        as SB3's RadPPO uses ``1 − progress_remaining`` after each rollout)."""
        total = check_int(total_frames, "total_frames", 1, meaning="the training budget in frames")
        self.elapsed = min(1.0, max(0.0, float(frames) / total))

    def ccer_weight(self, elapsed: float | None = None) -> float:
        """``w`` at ``elapsed`` (default: the progress last set), by :func:`ccer_weight`."""
        return ccer_weight(self.elapsed if elapsed is None else elapsed, self.ccer_weight_max, self.ccer_weight_ramp)

    # ---------------------------------------------------------------- advantages

    @property
    def ccer_estimator(self) -> GAE:
        """The regret's GAE: the CCER critic as value network, the value estimator's ``gamma`` and ``lmbda``."""
        reward_gae = self.value_estimator
        if not isinstance(reward_gae, GAE):
            raise UnsupportedConfigError(
                f"RadPPOLoss computes the CCER advantage with GAE, as the reward's; the value estimator is "
                f"{type(reward_gae).__name__}: call make_value_estimator(ValueEstimators.GAE, gamma=..., lmbda=...)",
                "value_type",
            )
        est = self._ccer_estimator
        if est is None or float(est.gamma) != float(reward_gae.gamma) or float(est.lmbda) != float(reward_gae.lmbda):
            est = GAE(gamma=float(reward_gae.gamma), lmbda=float(reward_gae.lmbda), value_network=self.ccer_critic,
                      average_gae=False, time_dim=reward_gae.time_dim)  # fmt: skip
            k = self.tensor_keys
            est.set_keys(reward=k.ccer_regret, value=k.ccer_value, advantage=k.ccer_advantage,
                         value_target=k.ccer_value_target, done=k.done, terminated=k.terminated)  # fmt: skip
            self.__dict__["_ccer_estimator"] = est  # not a submodule: its network is self.ccer_critic
        return est

    def compute_advantages(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Both GAEs of a batch of trajectories, in place: ``advantage`` / ``value_target`` (the reward's,
        with the value critic) and ``ccer_advantage`` / ``ccer_value_target`` (the regret's, with the CCER critic)."""
        with torch.no_grad():
            self.value_estimator(
                tensordict, params=self._cached_critic_network_params_detached, target_params=self.target_critic_network_params
            )
            self.ccer_estimator(tensordict)
        return tensordict

    def _maybe_normalize_advantage(self, advantage: torch.Tensor, tensordict: TensorDictBase, *, update_norm: bool) -> torch.Tensor:
        """ClipPPOLoss's hook, returning the combined advantage ``norm(A) + w·norm(A^CCER)`` the surrogate runs on."""
        advantage = super()._maybe_normalize_advantage(advantage, tensordict, update_norm=update_norm)
        ccer = -tensordict.get(self.tensor_keys.ccer_advantage)  # A^CCER = −(δ(z, a) − δ(z)), eq. 4
        if self.normalize_advantage and ccer.numel() > 1:
            ccer = self._standardize_advantage(ccer, tensordict)
        return advantage + self.ccer_weight() * ccer

    # ---------------------------------------------------------------- the loss

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """ClipPPOLoss's terms on the combined advantage, with ``loss_ccer_critic`` and ``ccer_weight``."""
        keys = self.tensor_keys
        if tensordict.get(keys.ccer_advantage, None) is None:
            if tensordict.get(keys.advantage, None) is not None:
                raise InvalidArgumentError(
                    f"the tensordict holds `{keys.advantage}` but not `{keys.ccer_advantage}`: compute both on whole "
                    "trajectories with loss.compute_advantages(data) before shuffling them into minibatches",
                    "tensordict",
                )
            tensordict = self.compute_advantages(tensordict.clone(False))
        out = super().forward(tensordict)
        pred = self.ccer_critic(tensordict.select(*self.ccer_critic.in_keys).clone(False)).get(keys.ccer_value)
        target = tensordict.get(keys.ccer_value_target)
        critic_loss = distance_loss(target, pred, loss_function=self.loss_critic_type)
        out.set("loss_ccer_critic", self.ccer_critic_coeff * self._reduce_loss(critic_loss, tensordict).squeeze(-1))
        out.set("ccer_weight", torch.tensor(self.ccer_weight()))
        return out

    @property
    def out_keys(self) -> list[str]:
        return [*super().out_keys, "loss_ccer_critic", "ccer_weight"]

    @out_keys.setter
    def out_keys(self, values: Any) -> None:
        self._out_keys = values
