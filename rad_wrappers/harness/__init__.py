"""One harness for train, eval, attack-train, CHT and bench (docs/harness.md).

- :func:`env_family`, :func:`register_env_family`, :func:`default_t_adv`: the env-family taxonomy of an id;
- :func:`make_env`: the one env factory (the same observation pipeline for training and evaluation);
- :func:`algorithms`, :func:`algo_class`, :func:`supports`, :func:`wraps_regret`: the algorithm registry;
- :func:`model_kwargs`, :func:`vec_normalize_kwargs`: recipe keys made Python objects at build time;
- :func:`load_run`: a ``rad train`` run directory read back (model, algorithm, VecNormalize, config).
"""

from rad_wrappers.harness.envs import env_thunk, make_env, member_seed
from rad_wrappers.harness.families import FAMILIES, default_t_adv, env_family, register_env_family
from rad_wrappers.harness.recipes import budget_timesteps, linear_schedule, model_kwargs, vec_normalize_kwargs
from rad_wrappers.harness.registry import SPECS, AlgoSpec, algo_class, algorithms, canonical, supports, wraps_regret
from rad_wrappers.harness.runs import Run, load_run, vec_normalize_path

__all__ = [
    "FAMILIES",
    "SPECS",
    "AlgoSpec",
    "Run",
    "algo_class",
    "algorithms",
    "budget_timesteps",
    "canonical",
    "default_t_adv",
    "env_family",
    "env_thunk",
    "linear_schedule",
    "load_run",
    "make_env",
    "member_seed",
    "model_kwargs",
    "register_env_family",
    "supports",
    "vec_normalize_kwargs",
    "vec_normalize_path",
    "wraps_regret",
]
