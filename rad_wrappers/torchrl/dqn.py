"""RAD-DRN (section 4.2, algorithm 1 of the paper) as a torchrl loss module.

RAD-DRN learns the q-regret ``δ(z, a) = r^δ + γ·E[min_a' δ(z', a')]`` on the per-step regret
``r^δ`` and acts by ``argmin_a δ(z, a)``. In torchrl terms:

- :class:`ArgminQValueModule` is torchrl's ``QValueModule`` with ``argmin`` for ``argmax``: it writes the
  action of least regret and ``chosen_action_value = min_a δ(z, a)``;
  :class:`ArgminQValueActor` is ``QValueActor`` ending in it (the collection policy, with any
  exploration module after it, e.g. ``EGreedyModule``).
- :class:`RadDQNLoss` is ``DQNLoss`` on such an actor. torchrl's TD(0) target reads the value network's
  ``chosen_action_value`` at the next observation (with the target parameters), which the argmin
  module makes ``min_a' δ̂(z', a'; w⁻)``: the target is ``r^δ + γ·(1 − terminated)·min_a' δ̂(z', a'; w⁻)``,
  as :class:`~rad_wrappers.sb3.RadDRN`'s. The reward it reads is ``("next", "ccer_regret")``, written by
  :class:`~rad_wrappers.torchrl.CCERTransform`, so the env's own reward stays in ``reward``.

Everything else is torchrl's: replay buffers, collectors, ``SoftUpdate``/``HardUpdate`` target updates,
double DQN (``double_dqn=True`` picks ``argmin`` with the online network, scores it with the target one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict.utils import NestedKey
from torchrl.modules import QValueActor, QValueModule
from torchrl.objectives import DQNLoss

from rad_wrappers.ccer import CCER_REGRET
from rad_wrappers.error import InvalidArgumentError, UnsupportedConfigError

__all__ = ["ArgminQValueModule", "ArgminQValueActor", "RadDQNLoss"]


class ArgminQValueModule(QValueModule):  # type: ignore[misc]
    """torchrl's ``QValueModule`` that picks the action of *least* value: ``argmin_a δ(z, a)``.

    Takes QValueModule's arguments (one-hot, multi-one-hot and categorical action spaces); writes
    ``action``, ``action_value`` and ``chosen_action_value = min_a δ(z, a)``. Action masks are not
    supported (QValueModule fills masked actions with the lowest float, which ``argmin`` would pick).

    ``argmin_policy = True`` says so to anything that scores the network (as for
    :class:`~rad_wrappers.sb3.RadDRN`'s policies).

    Example:
        >>> import torch
        >>> from rad_wrappers.torchrl import ArgminQValueModule
        >>> module = ArgminQValueModule(action_space="categorical")
        >>> action, values, chosen = module(torch.tensor([1.0, 5.0, 3.0]))
        >>> int(action), float(chosen)
        (0, 1.0)
    """

    argmin_policy = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("action_mask_key") is not None:
            raise UnsupportedConfigError(
                "ArgminQValueModule does not take `action_mask_key`: QValueModule masks by filling the lowest "
                "float, which argmin would pick; mask the regret estimates (+inf at forbidden actions) in the network",
                "action_mask_key",
            )
        super().__init__(*args, **kwargs)

    @staticmethod
    def _one_hot(value: torch.Tensor) -> torch.Tensor:
        return (value == value.min(dim=-1, keepdim=True)[0]).to(torch.long)

    @staticmethod
    def _categorical(value: torch.Tensor) -> torch.Tensor:
        return torch.argmin(value, dim=-1).to(torch.long)


class ArgminQValueActor(QValueActor):  # type: ignore[misc]
    """torchrl's ``QValueActor`` ending in :class:`ArgminQValueModule`: acts by ``argmin_a δ(z, a)``.

    Takes ``QValueActor``'s arguments (``module``, ``in_keys``, ``spec``, ``action_space``, ...).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import OneHot
        >>> from rad_wrappers.torchrl import ArgminQValueActor
        >>> net = torch.nn.Linear(2, 3)
        >>> with torch.no_grad():
        ...     _ = net.weight.zero_(); _ = net.bias.copy_(torch.tensor([1.0, 5.0, 3.0]))
        >>> actor = ArgminQValueActor(net, in_keys=["observation"], spec=OneHot(3))
        >>> td = actor(TensorDict({"observation": torch.zeros(4, 2)}, [4]))
        >>> td["action"][0].tolist(), td["chosen_action_value"][0].tolist()
        ([1, 0, 0], [1.0])
    """

    argmin_policy = True

    def __init__(self, module: Any, **kwargs: Any) -> None:
        if kwargs.get("action_mask_key") is not None:
            raise UnsupportedConfigError(
                "ArgminQValueActor does not take `action_mask_key` (see ArgminQValueModule)", "action_mask_key"
            )
        super().__init__(module, **kwargs)
        argmax = self.module[-1]
        self.module[-1] = ArgminQValueModule(
            action_space=argmax.action_space,
            action_value_key=argmax.action_value_key,
            out_keys=list(argmax.out_keys),
            spec=argmax.spec,
            safe=argmax.safe,
            strict_shape=argmax.strict_shape,
        )


def _selects_argmin(value_network: Any) -> bool:
    """Whether a value network ends in an :class:`ArgminQValueModule` (a torchrl ``QValueModule`` takes argmax)."""
    modules = list(value_network.modules()) if isinstance(value_network, torch.nn.Module) else []
    qvalue = [m for m in modules if isinstance(m, QValueModule)]
    return bool(qvalue) and all(isinstance(m, ArgminQValueModule) for m in qvalue)


class RadDQNLoss(DQNLoss):  # type: ignore[misc]
    """RAD-DRN's loss: torchrl's ``DQNLoss`` regressing ``δ(z, a)`` on ``r^δ + γ·min_a' δ̂(z', a'; w⁻)``.

    Takes every argument of ``DQNLoss``; the differences:

    - ``value_network``: an :class:`ArgminQValueActor` (or anything ending in an
      :class:`ArgminQValueModule`); a plain ``nn.Module`` mapping observations to ``δ(z, ·)`` is
      wrapped in one (``action_space`` then says which). A torchrl ``QValueActor`` (argmax) is
      refused: its target would be the ``max``.
    - the reward key defaults to ``"ccer_regret"`` (what :class:`~rad_wrappers.torchrl.CCERTransform`
      writes under ``"next"``); ``set_keys(reward="reward")`` for an env whose reward already is the
      regret (``CCERTransform(output="regret")``).
    - ``loss_function`` defaults to ``"l2"`` (algorithm 1's squared error), as torchrl's.

    The default value estimator is torchrl's TD(0) (``make_value_estimator(gamma=0.99)`` sets γ).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import OneHot
        >>> from rad_wrappers.torchrl import RadDQNLoss
        >>> loss = RadDQNLoss(torch.nn.Linear(2, 3), action_space=OneHot(3))
        >>> loss.make_value_estimator(gamma=0.9)
        >>> data = TensorDict({"observation": torch.zeros(4, 2), "action": OneHot(3).rand([4]),
        ...     "next": {"observation": torch.zeros(4, 2), "ccer_regret": torch.ones(4, 1),
        ...              "reward": torch.zeros(4, 1), "done": torch.zeros(4, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(4, 1, dtype=torch.bool)}}, [4])
        >>> float(loss(data)["loss"].detach()) >= 0
        True
    """

    @dataclass
    class _AcceptedKeys(DQNLoss._AcceptedKeys):  # type: ignore[misc]
        """``DQNLoss``'s keys; the reward is the per-step regret, ``("next", "ccer_regret")``."""

        reward: NestedKey = CCER_REGRET

    default_keys = _AcceptedKeys

    def __init__(self, value_network: Any, *, action_space: Any = None, **kwargs: Any) -> None:
        if not isinstance(value_network, torch.nn.Module):
            raise InvalidArgumentError(
                f"`value_network` must be a torch module (an ArgminQValueActor), got {type(value_network).__name__}",
                "value_network",
            )
        if not any(isinstance(m, QValueModule) for m in value_network.modules()) and not hasattr(value_network, "in_keys"):
            value_network = ArgminQValueActor(value_network, spec=action_space if not isinstance(action_space, str) else None,
                                              action_space=action_space if isinstance(action_space, str) else None)  # fmt: skip
        if not _selects_argmin(value_network):
            raise InvalidArgumentError(
                f"RAD-DRN's target is the min over next actions, but the value network ({type(value_network).__name__}) "
                "selects by argmax (torchrl's QValueModule): build it as rad_wrappers.torchrl.ArgminQValueActor(net, ...)",
                "value_network",
            )
        super().__init__(value_network, action_space=action_space, **kwargs)
