"""The bench's plain data: suites, methods, attacks and the paper's radii (appendix C).

Nothing here runs anything; :mod:`rad_wrappers.suite.plan` turns these tables into cells.
"""

from __future__ import annotations

__all__ = [
    "SUITES",
    "SUITE_METHODS",
    "TWIN_TRANSFER",
    "TRANSFER_SKIPS",
    "METHODS",
    "DISCRETE_ONLY",
    "VANILLA",
    "ATTACKS",
    "PAPER_EPS",
    "MUJOCO_MAD_EPS",
    "MAD_WC_FAMILIES",
    "ATTACK_TITLES",
    "attack_eps",
    "twin_of",
]

_CLASSIC = ("CartPole-v1",)
_HIGHWAY = ("rad/highway-fast-v0", "rad/merge-v0", "rad/roundabout-v0", "rad/intersection-v0")
_MUJOCO = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")
_ATARI = ("ALE/Pong-v5",)
# dm-control's suite through shimmy: the common state-based benchmark tasks (DrQ, TD-MPC, SAC-AE
# tables), walker, cheetah and hopper locomotion and a swing-up; every one has an exact analytic oracle.
_DMC = ("dm_control/walker-walk-v0", "dm_control/cheetah-run-v0", "dm_control/hopper-hop-v0", "dm_control/cartpole-swingup-v0")

#: ``--suite`` name → the env ids it trains on.
SUITES: dict[str, tuple[str, ...]] = {
    "classic": _CLASSIC,
    "highway": _HIGHWAY,
    "mujoco": _MUJOCO,
    "atari": _ATARI,
    "dmc": _DMC,
    "all": _CLASSIC + _HIGHWAY + _MUJOCO + _ATARI + _DMC,
    # The main job (`make demo`): rad/RiskyPath-v0, the small road whose CCER-optimal policy is known
    # (attacked at its design radius, 0.75 cells), and the highway twin at the paper's 3/255.
    "demo": ("rad/RiskyPath-v0", "rad/highway-fast-v0"),
}

#: The methods of a suite when ``--methods`` is not given (every suite not listed: all of :data:`METHODS`).
#: The demo compares the vanilla DQN with RAD-DRN and its conservatism trick, the paper's highway methods.
SUITE_METHODS: dict[str, tuple[str, ...]] = {"demo": ("dqn", "rad-drn", "rad-drn-util")}

#: Suites whose ``rad/`` twins are also evaluated on highway-env's own id (one row each).
TWIN_TRANSFER = frozenset({"highway", "all"})
#: Attacks not repeated on highway-env's own id: the critical point attack plans ``max_sequences × m``
#: simulated steps from a deep copy of the env before each attack, which costs minutes per episode in
#: pure-Python highway-env (hours per suite on 2 cores) and milliseconds on the twin.
TRANSFER_SKIPS = frozenset({"critical"})

#: ``--methods`` choices, in the table's row order.
METHODS = ("dqn", "ppo", "rad-drn", "rad-drn-util", "rad-ppo", "rad-cht")
#: Methods that need discrete actions (continuous action spaces get ppo, rad-ppo and rad-cht only).
DISCRETE_ONLY = frozenset({"dqn", "rad-drn", "rad-drn-util"})
#: The undefended baselines the summary compares the RAD methods with.
VANILLA = ("dqn", "ppo")

#: ``--attacks`` choices, in the table's column order.
ATTACKS = ("none", "wc", "pgd", "timed", "critical")

#: The paper's PGD radius per env family (appendix C / table 2): 3/255 highway, 5/255 MuJoCo and Atari.
#: Classic control is not in the paper; it takes the highway radius, the classic recipe's CCER eps.
#: dm-control is not in the paper either; its observations are unnormalised physical state like
#: MuJoCo's, so it takes the MuJoCo radius.
PAPER_EPS: dict[str, float] = {"highway": 3 / 255, "mujoco": 5 / 255, "atari": 5 / 255, "dmc": 5 / 255, "classic": 3 / 255}

#: On MuJoCo the paper's "WC" column is MAD at this radius (no adversary is trained there).
MUJOCO_MAD_EPS = 0.15
#: The families whose "WC" column is MAD at :data:`MUJOCO_MAD_EPS` rather than a trained adversary:
#: continuous control, as SA-PPO evaluates it (dm-control by analogy with MuJoCo).
MAD_WC_FAMILIES = frozenset({"mujoco", "dmc"})

#: Column titles of table.md.
ATTACK_TITLES = {"none": "unperturbed", "wc": "WC", "pgd": "PGD", "timed": "timed", "critical": "critical"}


def attack_eps(family: str) -> float:
    """The paper's radius of the gradient attacks on ``family`` (:data:`PAPER_EPS`)."""
    return PAPER_EPS.get(family, PAPER_EPS["classic"])


def twin_of(env_id: str) -> str | None:
    """highway-env's id of a ``rad/`` highway twin (``rad/merge-v0`` → ``merge-v0``), else ``None``."""
    return env_id.removeprefix("rad/") if env_id.startswith("rad/") else None
