"""The bench's budgets: training steps, evaluation seeds × repeats, adversary steps, attack grids.

``smoke`` proves the pipeline (seconds per cell), ``small`` is a CPU afternoon, ``paper`` is
appendix C's protocol (50 seeds × 10 repeats). ``demo`` is the profile of the demo suite (the main
job), sized to finish in under 10 minutes on 2 cores. Training steps come from the recipe's
``timesteps: {smoke, small, paper}`` when it has them (the ``demo`` profile reads ``small``'s
there unless the recipe names ``demo``), else from :data:`FALLBACK_TIMESTEPS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Budget", "BUDGETS", "FALLBACK_TIMESTEPS", "train_timesteps"]


@dataclass(frozen=True)
class Budget:
    """One budget profile.

    Attributes:
        name: ``smoke``, ``small``, ``paper`` or ``demo``.
        seeds: evaluation episodes per repeat (episode ``i`` reset with seed ``base + i``).
        repeats: repeats of the same seeds (each one ``evaluate(..., repeat=r)`` call).
        adversary_fraction: the WC adversary's steps as a share of its recipe's ``timesteps``.
        adversary_min: at least this many adversary steps.
        util_episodes: episodes of the conservatism trick's chooser (``None``: the recipe's ``n_episodes``).
        timed: the timed attack's frequencies (share of steps attacked).
        critical: the critical point attack's radii, as multiples of the paper's eps.
        critical_options: ``m``, ``n``, ``max_sequences`` of the critical point attack (``None``: its defaults).
        cht_levels: RAD-CHT levels.
        bootstrap_reps: rliable's bootstrap repetitions.
        recipe_key: which entry of a recipe's ``timesteps`` mapping this budget reads.
    """

    name: str
    seeds: int
    repeats: int
    adversary_fraction: float
    adversary_min: int
    util_episodes: int | None
    timed: tuple[float, ...]
    critical: tuple[float, ...]
    critical_options: dict[str, int]
    cht_levels: int
    bootstrap_reps: int
    recipe_key: str


BUDGETS: dict[str, Budget] = {
    "smoke": Budget("smoke", seeds=2, repeats=1, adversary_fraction=0.05, adversary_min=600, util_episodes=10,
                    timed=(0.25, 1.0), critical=(1.0, 4.0), critical_options={"m": 3, "n": 1, "max_sequences": 4},
                    cht_levels=1, bootstrap_reps=500, recipe_key="smoke"),
    "small": Budget("small", seeds=10, repeats=1, adversary_fraction=0.5, adversary_min=2000, util_episodes=100,
                    timed=(0.1, 0.25, 0.5, 1.0), critical=(1.0, 2.0, 4.0), critical_options={"m": 5, "n": 2, "max_sequences": 16},
                    cht_levels=2, bootstrap_reps=2000, recipe_key="small"),
    "paper": Budget("paper", seeds=50, repeats=10, adversary_fraction=1.0, adversary_min=1, util_episodes=None,
                    timed=(0.1, 0.25, 0.5, 0.75, 1.0), critical=(1.0, 2.0, 4.0, 8.0), critical_options={},
                    cht_levels=3, bootstrap_reps=2000, recipe_key="paper"),
    "demo": Budget("demo", seeds=10, repeats=1, adversary_fraction=0.5, adversary_min=2000, util_episodes=None,
                   timed=(0.25, 1.0), critical=(1.0, 4.0), critical_options={"m": 3, "n": 1, "max_sequences": 8},
                   cht_levels=1, bootstrap_reps=2000, recipe_key="demo"),
}  # fmt: skip

#: Training steps per env family and budget when the recipe has no ``timesteps`` mapping.
FALLBACK_TIMESTEPS: dict[str, dict[str, int]] = {
    "classic": {"smoke": 1500, "small": 30_000, "paper": 100_000, "demo": 20_000},
    "highway": {"smoke": 600, "small": 5_000, "paper": 10_000, "demo": 5_000},
    "mujoco": {"smoke": 1_000, "small": 200_000, "paper": 1_000_000, "demo": 20_000},
    "atari": {"smoke": 1_000, "small": 100_000, "paper": 3_000_000, "demo": 20_000},
    "dmc": {"smoke": 1_000, "small": 200_000, "paper": 1_000_000, "demo": 20_000},
}


def train_timesteps(recipe: dict[str, Any], family: str, budget: Budget) -> int:
    """The training steps of ``recipe`` at ``budget``: ``recipe["timesteps"][budget]`` when present, else the fallback.

    The ``demo`` profile reads the recipe's ``demo`` entry, else falls back to its own table (the
    recipes' ``small`` entries are sized for an afternoon, not for the 10-minute main job).
    """
    table = recipe.get("timesteps")
    if isinstance(table, dict) and budget.recipe_key in table:
        return int(table[budget.recipe_key])
    return int(FALLBACK_TIMESTEPS.get(family, FALLBACK_TIMESTEPS["classic"])[budget.recipe_key])
