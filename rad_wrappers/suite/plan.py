"""From the bench's arguments to its cells, in an order that respects their dependencies.

Per env: a train cell per method (and the DQN and RAD-DRN that the conservatism trick needs, even
when they are not benchmarked themselves), a WC adversary per benchmarked victim (not on MuJoCo,
where the paper's WC column is MAD at 0.15), then an eval cell per method × attack × parameter ×
repeat × evaluation env.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rad_wrappers.harness import env_family, make_env
from rad_wrappers.suite.budgets import Budget, train_timesteps
from rad_wrappers.suite.catalog import DISCRETE_ONLY, MAD_WC_FAMILIES, METHODS, MUJOCO_MAD_EPS, TRANSFER_SKIPS, TWIN_TRANSFER, attack_eps, twin_of
from rad_wrappers.suite.cells import Cell

__all__ = ["EnvInfo", "Plan", "EVAL_SEED", "env_info", "methods_for", "build_plan"]

#: Episode ``i`` of every evaluation is reset with seed ``EVAL_SEED + i`` (apart from the training seeds).
EVAL_SEED = 1000


@dataclass(frozen=True)
class EnvInfo:
    """What the plan needs to know of an env.

    Attributes:
        env: the id; family: its env family (:func:`rad_wrappers.harness.env_family`);
        discrete: whether its actions are discrete;
        eps: the radius of its gradient and critical point attacks: the env's own ``design_eps`` when
            it has one (``rad/RiskyPath-v0``: 0.75 cells), else the paper's for the family.
    """

    env: str
    family: str
    discrete: bool
    eps: float


def env_info(env_id: str) -> EnvInfo:
    """Builds ``env_id`` once to read its action space.

    Raises:
        InvalidArgumentError: the id is not registered or its package is missing (``arg="envs"``).
    """
    import gymnasium as gym

    from rad_wrappers.error import InvalidArgumentError, RadError

    family = env_family(env_id)
    try:
        env = make_env(env_id, purpose="eval")
    except RadError as err:
        raise InvalidArgumentError(f"--envs {env_id}: {err}", "envs") from None
    try:
        discrete = isinstance(env.action_space, gym.spaces.Discrete)
        design = getattr(env.unwrapped, "design_eps", None)
    finally:
        env.close()
    return EnvInfo(env_id, family, discrete, float(design) if design is not None else attack_eps(family))


def methods_for(info: EnvInfo, methods: tuple[str, ...]) -> tuple[str, ...]:
    """The ``methods`` that ``info``'s action space allows (continuous: ppo, rad-ppo, rad-cht)."""
    return tuple(m for m in methods if info.discrete or m not in DISCRETE_ONLY)


@dataclass
class Plan:
    """The cells of a bench, in dependency order, and what the report needs to group them.

    Attributes:
        cells: every cell, each after the cells it depends on.
        evals: eval cell id → its labels (env, eval_env, method, attack, param, repeat).
        envs: the env infos, in suite order; methods: env → the methods benchmarked on it.
        eval_envs: env → the ids it is evaluated on.
    """

    cells: list[Cell] = field(default_factory=list)
    evals: dict[str, dict[str, Any]] = field(default_factory=dict)
    envs: list[EnvInfo] = field(default_factory=list)
    methods: dict[str, tuple[str, ...]] = field(default_factory=dict)
    eval_envs: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def add(self, cell: Cell) -> Cell:
        if all(c.id != cell.id for c in self.cells):
            self.cells.append(cell)
        return cell


def _recipe(recipe: dict[str, Any], algo: str) -> dict[str, Any]:
    """The recipe as a cell keeps it: the entries ``algo`` reads (``train.RECIPE_KEYS``; a vanilla agent does
    not read ``ccer`` or ``oracle``, so changing RAD's oracle does not retrain it), without the ``timesteps``
    table (the cell holds its own resolved steps, so another budget's entry changing does not retrain this one).

    The ``oracle`` entry's ``prefer`` is written out when a regret algorithm's recipe leaves it to ``for_env``
    (``{prefer: DEFAULT_PREFER}``, what training then does): the key then changes with that default, so a
    cell trained before it preferred the simulation oracles (highway-env's, issue 12) is not reused."""
    from rad_wrappers.oracles.selection import DEFAULT_PREFER
    from rad_wrappers.train import RECIPE_KEYS

    kept = {k: v for k, v in recipe.items() if k != "timesteps" and algo in RECIPE_KEYS.get(k, (algo,))}
    if algo in RECIPE_KEYS["oracle"]:
        kept["oracle"] = {"prefer": DEFAULT_PREFER, **(kept.get("oracle") or {})}
    return kept


def _checkpoint_freq(timesteps: int) -> int:
    return max(10_000, timesteps // 10)


def _train_cell(plan: Plan, info: EnvInfo, method: str, budget: Budget, seed: int, trained: dict[str, Cell]) -> Cell:
    from rad_wrappers.train import load_recipe

    if method in trained:
        return trained[method]
    if method == "rad-cht":
        from rad_wrappers.attack_train import load_adversary_recipe

        agent = "rad-drn" if info.discrete else "rad-ppo"
        recipe = load_recipe(info.env, agent)
        kind = "neighbourhood" if info.discrete else "continuous"
        try:
            adversary_recipe: dict[str, Any] | None = load_adversary_recipe(info.env, kind)
        except Exception:  # CHT falls back to its own defaults; they are part of its code version
            adversary_recipe = None
        adv_steps = _adversary_steps(adversary_recipe or {"timesteps": 10_000}, budget)
        spec = {"env": info.env, "method": method, "seed": seed,
                "cht": {"agent": agent, "levels": budget.cht_levels, "agent_timesteps": train_timesteps(recipe, info.family, budget),
                        "adversary_timesteps": adv_steps, "episodes": budget.seeds, "agent_recipe": _recipe(recipe, agent),
                        "adversary_kind": kind, "adversary_recipe": adversary_recipe}}  # fmt: skip
        cell = Cell("train", f"{info.env}-{method}-s{seed}", spec)
    else:
        overrides = [f"n_episodes={budget.util_episodes}"] if method == "rad-drn-util" and budget.util_episodes else None
        recipe = load_recipe(info.env, method, overrides=overrides)
        steps = train_timesteps(recipe, info.family, budget)
        spec = {"env": info.env, "method": method, "algo": method, "seed": seed, "timesteps": steps, "recipe": _recipe(recipe, method),
                "checkpoint_freq": _checkpoint_freq(steps)}  # fmt: skip
        deps = {}
        if method == "rad-drn-util":
            deps = {"value": _train_cell(plan, info, "dqn", budget, seed, trained).id, "regret": _train_cell(plan, info, "rad-drn", budget, seed, trained).id}
        cell = Cell("train", f"{info.env}-{method}-s{seed}", spec, deps)
    trained[method] = plan.add(cell)
    return cell


def _adversary_steps(recipe: dict[str, Any], budget: Budget) -> int:
    full = int(recipe.get("timesteps", 10_000))
    return max(min(budget.adversary_min, full), int(round(full * budget.adversary_fraction)))


def _adversary_cell(plan: Plan, info: EnvInfo, method: str, victim: Cell, budget: Budget, seed: int) -> Cell:
    from rad_wrappers.attack_train import load_adversary_recipe
    from rad_wrappers.train import load_recipe

    recipe = load_adversary_recipe(info.env, "neighbourhood")
    steps = _adversary_steps(recipe, budget)
    train_algo = victim.spec["cht"]["agent"] if method == "rad-cht" else method
    victim_eps = float(load_recipe(info.env, train_algo)["ccer"]["eps"])
    eps = float(recipe["env"].get("radius_scale", 1.2)) * victim_eps  # appendix C: 1.2 x the victim's training eps
    spec = {"env": info.env, "method": method, "adversary_kind": "neighbourhood", "timesteps": steps, "seed": seed, "eps": eps,
            "victim_eps": victim_eps, "recipe": recipe, "checkpoint_freq": _checkpoint_freq(steps)}  # fmt: skip
    return plan.add(Cell("adversary", f"{info.env}-{method}-wc-s{seed}", spec, {"victim": victim.id}))


def _settings(info: EnvInfo, attack: str, budget: Budget) -> list[tuple[float | None, dict[str, Any]]]:
    """``(param, evaluate kwargs)`` of each point of ``attack``'s grid on ``info``'s env."""
    eps = info.eps
    if attack == "none":
        return [(None, {"attack": "none"})]
    if attack == "wc":
        if info.family in MAD_WC_FAMILIES:
            return [(MUJOCO_MAD_EPS, {"attack": "mad", "eps": MUJOCO_MAD_EPS})]
        return [(None, {"attack": "policy"})]
    if attack == "pgd":
        return [(eps, {"attack": "pgd", "eps": eps})]
    if attack == "timed":
        return [(f, {"attack": "timed", "eps": eps, "budget": f}) for f in budget.timed]
    return [(eps * k, {"attack": "critical", "eps": eps * k, **budget.critical_options}) for k in budget.critical]


def build_plan(envs: list[EnvInfo], methods: tuple[str, ...], attacks: tuple[str, ...], budget: Budget, seed: int, suite: str) -> Plan:
    """Every cell of the bench, train cells first, then adversaries, then evaluations."""
    plan = Plan(envs=list(envs))
    victims: dict[tuple[str, str], Cell] = {}
    for info in envs:
        trained: dict[str, Cell] = {}
        ms = methods_for(info, tuple(m for m in METHODS if m in methods))
        plan.methods[info.env] = ms
        twin = twin_of(info.env) if suite in TWIN_TRANSFER and info.family == "highway" else None
        plan.eval_envs[info.env] = (info.env,) + ((twin,) if twin else ())
        for m in ms:
            victims[info.env, m] = _train_cell(plan, info, m, budget, seed, trained)
    adversaries: dict[tuple[str, str], Cell] = {}
    if "wc" in attacks:
        for info in envs:
            if info.family in MAD_WC_FAMILIES:
                continue
            for m in plan.methods[info.env]:
                adversaries[info.env, m] = _adversary_cell(plan, info, m, victims[info.env, m], budget, seed)
    for info in envs:
        for m in plan.methods[info.env]:
            victim = victims[info.env, m]
            for attack in attacks:
                for param, kwargs in _settings(info, attack, budget):
                    for repeat in range(budget.repeats):
                        for eval_env in plan.eval_envs[info.env]:
                            if eval_env != info.env and attack in TRANSFER_SKIPS:
                                continue
                            spec = {"env": info.env, "eval_env": eval_env, "method": m, "attack": attack, "param": param, "repeat": repeat,
                                    "evaluate": {**kwargs, "episodes": budget.seeds, "seed": EVAL_SEED}}  # fmt: skip
                            deps = {"victim": victim.id}
                            if kwargs["attack"] == "policy":
                                deps["adversary"] = adversaries[info.env, m].id
                            label = f"{attack}{'' if param is None else f'{param:.4g}'}"
                            cell = plan.add(Cell("eval", f"{info.env}-{m}-{label}-r{repeat}-on-{eval_env}", spec, deps))
                            plan.evals[cell.id] = {"env": info.env, "eval_env": eval_env, "method": m, "attack": attack, "param": param,
                                                   "repeat": repeat}  # fmt: skip
    return plan
