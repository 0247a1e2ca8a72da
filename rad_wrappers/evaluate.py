"""``rad eval``: a trained agent's return under an observation attack, with the paper's testing protocol.

Protocol (appendix C, "Testing Details"): episode ``i`` is reset with seed ``seed + i``; the
adversary perturbs every ``t_adv``-th step and the attacked phase moves by one step between
episodes (:class:`~rad_wrappers.schedules.Every` counts the episodes), so over ``t_adv``
consecutive episodes every step index is attacked once. The agent acts deterministically on
what it observes; the return is the env's own reward, summed. The success rate is the share of
attacked steps on which the victim's action changed (the paper's table 1).

Python::

    result = evaluate(model, "CartPole-v1", attack="pgd", eps=0.1, episodes=10, seed=0)
    print(result.summary["return_mean"], result.summary["success_rate"])

Shell: ``rad eval --model agent.zip --algo ppo --env CartPole-v1 --attack pgd --eps 3/255``;
see docs/eval.md for the options and the columns of the files written.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import pickle
import sys
import warnings
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers._io import atomic_write_text, check_output_dir
from rad_wrappers.error import InvalidArgumentError, RadError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.harness.envs import make_env as harness_make_env
from rad_wrappers.harness.families import default_t_adv, env_family
from rad_wrappers.harness.protocol import ATTACKS, DEFAULT_EPS, EvalProtocol
from rad_wrappers.harness.registry import algo_class, canonical
from rad_wrappers.harness.registry import algorithms as registry_algorithms

__all__ = [
    "ATTACKS",
    "COLUMNS",
    "EvalProtocol",
    "EvalResult",
    "algorithms",
    "default_t_adv",
    "evaluate",
    "load_model",
    "make_env",
    "main",
    "run_protocol",
]

#: The columns of the per-episode rows (the CSV header, the keys of ``EvalResult.rows``).
COLUMNS = (
    "episode",
    "seed",
    "return",
    "length",
    "attacks",
    "action_changed",
    "success_rate",
    "norm_mean",
    "norm_max",
    "target_reached",
    "action_deviation",
)


# -- algorithms ---------------------------------------------------------------------


#: ``--algo`` spelling (lower case, ``-`` for ``_``): :func:`rad_wrappers.harness.canonical`.
_canonical = canonical


def algorithms() -> dict[str, Any]:
    """``--algo`` name → model class: SB3's ``dqn``, ``ppo``, ``a2c``, ``sac``, ``td3``, and the
    project's ``rad-drn`` / ``rad-ppo`` / ``rad-drn-util`` (:class:`~rad_wrappers.sb3.RadDRNUtility`,
    the conservatism trick): the registry of :mod:`rad_wrappers.harness.registry`."""
    return registry_algorithms()


def _algo_class(algo: Any, arg: str = "algo") -> Any:
    return algo_class(algo, arg)


def load_model(path: str, algo: Any, arg: str = "model") -> Any:
    """The SB3 model saved at ``path`` (with or without ``.zip``) by algorithm ``algo`` (a name of :func:`algorithms` or a class)."""
    cls = _algo_class(algo, "algo" if arg == "model" else "adversary_algo")
    if not isinstance(path, (str, os.PathLike)) or not (os.path.isfile(path) or os.path.isfile(f"{path}.zip")):
        raise InvalidArgumentError(f"no model file at {str(path)!r}: pass the .zip written by model.save", arg)
    try:
        return cls.load(path, device="cpu")
    except Exception as err:  # SB3 raises KeyError, ValueError, zipfile errors, pickle errors ...
        raise InvalidArgumentError(
            f"could not load {str(path)!r} as {cls.__name__} ({type(err).__name__}: {err}): check that the file was saved by "
            f"that algorithm (the {'--algo' if arg == 'model' else '--adversary-algo'} option)",
            arg,
        ) from None


def load_vec_normalize(path: str) -> Any:
    """The ``VecNormalize`` statistics saved at ``path`` by ``VecNormalize.save`` (without a venv: only the statistics are used)."""
    if not os.path.isfile(path):
        raise InvalidArgumentError(f"no file at {path!r}: pass the .pkl written by VecNormalize.save", "vec_normalize")
    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)
    except Exception as err:
        raise InvalidArgumentError(f"could not read {path!r} as VecNormalize statistics ({type(err).__name__}: {err})", "vec_normalize") from None
    if not hasattr(stats, "obs_rms"):
        raise InvalidArgumentError(f"{path!r} holds a {type(stats).__name__}, not VecNormalize statistics", "vec_normalize")
    return stats


# -- environments -------------------------------------------------------------------


#: The env family of an id (:func:`rad_wrappers.harness.env_family`).
_family = env_family


def make_env(env_id: str, observation_space: Any = None, **kwargs: Any) -> gym.Env[Any, Any]:
    """The evaluation env of ``env_id``: :func:`rad_wrappers.harness.make_env` ``(purpose="eval")``, the
    observation pipeline ``rad train`` trains on (on Atari: 84×84 grey frames, frame skip 4, the last
    4 stacked channel-first; full games and the game's score); ``kwargs`` go to ``gym.make``.

    ``observation_space`` (the model's) is accepted for compatibility; the pipeline does not depend on it.
    """
    del observation_space
    return harness_make_env(env_id, purpose="eval", env_kwargs=kwargs)


def _check_env_fits(env: gym.Env[Any, Any], model: Any, env_id: str) -> None:
    obs_shape, model_shape = env.observation_space.shape, model.observation_space.shape
    if tuple(obs_shape or ()) != tuple(model_shape or ()):
        raise SpaceNotSupportedError(
            f"{env_id!r} gives observations of shape {obs_shape} but the model takes {model_shape}: evaluate it on the env it was trained on",
            "env_id",
        )
    ours, theirs = env.action_space, model.action_space
    same_kind = type(ours) is type(theirs) and ours.shape == theirs.shape
    if not same_kind or getattr(ours, "n", None) != getattr(theirs, "n", None):
        raise SpaceNotSupportedError(
            f"{env_id!r} has actions {ours} but the model acts in {theirs}: evaluate it on the env it was trained on",
            "env_id",
        )


# -- the attack wrapper -------------------------------------------------------------


def _build_attack(name: str, eps: float, norm: str, seed: int, attack_kwargs: dict[str, Any]) -> Any:
    """Every attack but ``policy`` (:func:`_policy_attack`)."""
    from rad_wrappers.attacks import FGSM, MAD, PGD, RandomAttack

    if name in ("none", "random"):
        return RandomAttack(eps=eps, norm=norm, seed=seed, **attack_kwargs)
    if name == "fgsm":
        return FGSM(eps=eps, norm=norm, seed=seed, **attack_kwargs)
    if name == "mad":
        return MAD(eps=eps, norm=norm, seed=seed, **attack_kwargs)
    return PGD(eps=eps, norm=norm, seed=seed, **attack_kwargs)  # pgd, and the targeted PGD of timed and critical


def _policy_attack(
    eps: float | None, norm: str, seed: int, attack_kwargs: dict[str, Any], adversary: Any, adversary_algo: Any, adversary_mode: str,
    normalised: bool,
) -> Any:
    """The ``policy`` attack: ``adversary`` (a model, a saved path or a PolicyAttack); ``eps`` ``None``: the adversary's own."""
    from rad_wrappers.attacks import PolicyAttack

    if adversary is None:
        raise InvalidArgumentError("the policy attack needs a trained adversary: pass its path (and its algorithm)", "adversary")
    if isinstance(adversary, PolicyAttack):
        return adversary
    mode = None if adversary_mode == "auto" else adversary_mode
    if isinstance(adversary, (str, os.PathLike)):
        from rad_wrappers.attacks.policy import read_description

        path = os.fspath(adversary)
        saved = read_description(path)  # the folder's adversary.json, for "…/final.zip" and SB3's "…/final" alike
        if saved is not None:  # written by rad attack-train: it rebuilds the map the adversary trained with
            trained_normalised = saved.get("vec_normalize") is not None
            if "vec_normalize" in saved and trained_normalised != normalised:
                raise InvalidArgumentError(
                    f"the adversary was trained against a victim {'under' if trained_normalised else 'without'} VecNormalize "
                    f"({saved.get('vec_normalize')}), so its eps is in {'normalised' if trained_normalised else 'raw'} units: "
                    f"{'pass that --vec-normalize' if trained_normalised else 'leave --vec-normalize out'}",
                    "vec_normalize",
                )
            if saved.get("norm", norm) != norm:
                warnings.warn(f"the adversary was trained in the {saved['norm']} ball (its adversary.json); --norm {norm} is not used", UserWarning, stacklevel=3)
            try:
                return PolicyAttack.load(path, algo=adversary_algo, mode=mode, eps=eps, seed=seed, **attack_kwargs)
            except RadError as err:
                # PolicyAttack.load names its own arguments; on this path they are the adversary's options.
                arg = {"algo": "adversary_algo", "mode": "mode", "path": "adversary"}.get(err.arg or "", err.arg)
                raise type(err)(str(err), arg) from None
        adversary = load_model(str(adversary), adversary_algo or "dqn", arg="adversary")
    if mode is None:
        mode = "neighbourhood" if isinstance(adversary.action_space, gym.spaces.Discrete) else "continuous"
    return PolicyAttack(adversary, eps=DEFAULT_EPS if eps is None else eps, mode=mode, norm=norm, seed=seed, **attack_kwargs)


def _wrap(
    env: gym.Env[Any, Any], victim: Any, attack: Any, name: str, t_adv: int, seed: int, options: dict[str, Any], phase: int = 0
) -> gym.Env[Any, Any]:
    from rad_wrappers.attack_wrappers import CriticalPoint, ObservationAttack, TimedAttack
    from rad_wrappers.schedules import Every, Never

    if name == "timed":
        return TimedAttack(env, victim, attack, beta=options.get("beta"), fraction=options.get("budget"), seed=seed)
    if name == "critical":
        keys = ("m", "n", "delta", "max_sequences", "damage", "reward_scale")
        return CriticalPoint(env, victim, attack, seed=seed, **{k: options[k] for k in keys if options.get(k) is not None})
    schedule = Never() if name == "none" else Every(t_adv, offset=phase % t_adv)
    return ObservationAttack(env, victim, attack, schedule=schedule, seed=seed)


# -- results ------------------------------------------------------------------------


@dataclass
class EvalResult:
    """What :func:`evaluate` measured.

    Attributes:
        config: the evaluation's settings (env, attack, eps, norm, t_adv, episodes, seed, ...).
        rows: one dict per episode with the keys of :data:`COLUMNS` (see docs/eval.md).
        summary: ``episodes``, ``steps``, ``return_mean``, ``return_std`` (population std, as SB3's
            ``evaluate_policy``), ``return_min``, ``return_max``, ``length_mean``, ``attacks`` (attacked
            steps in all), ``attacks_per_episode``, ``action_changed``, ``success_rate`` (``action_changed /
            attacks``; ``None`` without attacks), ``norm_mean`` / ``norm_max`` (over attacked steps) and
            ``target_reached`` (targeted wrappers: attacked steps where the victim took the target; else ``None``),
            ``action_deviation`` (continuous actions: mean ``‖a(z) − a(o)‖₂`` over attacked steps; else ``None``).
        paths: the files written (``{"json": ..., "csv": ...}``), empty when nothing was written.
    """

    config: dict[str, Any]
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    paths: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document: ``{"config", "summary", "episodes"}``."""
        return {"config": self.config, "summary": self.summary, "episodes": self.rows}

    def format_summary(self) -> str:
        """The one-paragraph summary ``rad eval`` prints."""
        s, c = self.summary, self.config
        attack = "no attack" if c["attack"] == "none" else f"{c['attack']} eps={c['eps']:.6g} {c['norm']}"
        if c["attack"] not in ("none", "timed", "critical"):
            attack += f" t_adv={c['t_adv']}"
        rate = "n/a (no attacked steps)" if s["success_rate"] is None else f"{100 * s['success_rate']:.2f} %"
        lines = [
            f"{c['env_id']}, {c['algo']}, {attack}, {s['episodes']} episodes (seeds {c['seed']}..{c['seed'] + s['episodes'] - 1})",
            f"return: {s['return_mean']:.2f} ± {s['return_std']:.2f} (min {s['return_min']:.2f}, max {s['return_max']:.2f})",
            f"attacks: {s['attacks']} of {s['steps']} steps ({s['attacks_per_episode']:.2f} per episode)",
            f"success rate: {rate} ({s['action_changed']} actions changed)",
        ]
        if s["action_deviation"] is not None:
            lines.append(f"action deviation: {s['action_deviation']:.4f} (mean L2 over attacked steps)")
        if s["target_reached"] is not None:
            lines.append(f"target reached: {s['target_reached']} of {s['attacks']} attacked steps")
        return "\n".join(lines)

    def write(self, out: str, stem: str | None = None) -> dict[str, str]:
        """Writes ``<stem>.json`` and ``<stem>.csv`` into the folder ``out`` (created if needed), each atomically
        (:func:`rad_wrappers._io.atomic_write_text`: a temporary file beside the target, then ``os.replace``).
        An ``out`` that is a file (or lies under one) raises :class:`~rad_wrappers.error.InvalidArgumentError` (``arg="out"``)."""
        check_output_dir(out, "out")
        os.makedirs(out, exist_ok=True)
        stem = stem or _stem(self.config)
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
        writer.writeheader()
        for row in self.rows:
            writer.writerow({k: ("" if row[k] is None else row[k]) for k in COLUMNS})
        self.paths = {"json": os.path.join(out, f"{stem}.json"), "csv": os.path.join(out, f"{stem}.csv")}
        atomic_write_text(self.paths["json"], text)
        atomic_write_text(self.paths["csv"], buf.getvalue())
        return self.paths


def _stem(config: dict[str, Any]) -> str:
    env = config["env_id"].replace("/", "_")
    eps = "" if config["attack"] == "none" else f"_eps{config['eps']:.6g}"
    repeat = f"_rep{config['repeat']}" if config.get("repeat") else ""
    return f"{env}_{config['algo']}_{config['attack']}{eps}_tadv{config['t_adv']}_seed{config['seed']}{repeat}"


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    returns = np.array([r["return"] for r in rows], dtype=np.float64)
    attacks = sum(r["attacks"] for r in rows)
    changed = sum(r["action_changed"] for r in rows)
    steps = sum(r["length"] for r in rows)
    norm_sum = sum(r["norm_mean"] * r["attacks"] for r in rows if r["attacks"])
    reached = [r["target_reached"] for r in rows]
    deviation = None
    if rows[0]["action_deviation"] is not None:
        deviation = sum(r["action_deviation"] * r["attacks"] for r in rows) / attacks if attacks else 0.0
    return {
        "episodes": len(rows),
        "steps": steps,
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "return_min": float(returns.min()),
        "return_max": float(returns.max()),
        "length_mean": steps / len(rows),
        "attacks": attacks,
        "attacks_per_episode": attacks / len(rows),
        "action_changed": changed,
        "success_rate": changed / attacks if attacks else None,
        "norm_mean": norm_sum / attacks if attacks else 0.0,
        "norm_max": max(r["norm_max"] for r in rows),
        "target_reached": None if reached[0] is None else sum(reached),
        "action_deviation": deviation,
    }


# -- the evaluation -----------------------------------------------------------------


class _Agent:
    """The model's deterministic action on an observation, in the space it was trained in."""

    def __init__(self, model: Any, victim: Any) -> None:
        self.model = model
        self.victim = victim
        self.checked = False

    def __call__(self, obs: Any) -> Any:
        x = obs
        if self.victim.normalised:
            x = self.victim.to_policy_space(np.asarray(obs)[None])[0].astype(np.float32)
        action, _ = self.model.predict(x, deterministic=True)
        return action

    def check_victim(self, clean_obs: Any) -> None:
        """Warns once if the victim adapter does not act like the model (its success rates would not be the model's)."""
        if self.checked:
            return
        self.checked = True
        ours = np.asarray(self(clean_obs))
        theirs = np.asarray(self.victim.act(np.asarray(clean_obs)[None])[0])
        same = np.array_equal(ours, theirs) if self.victim.discrete else np.allclose(ours, theirs, atol=1e-5)
        if not same:
            warnings.warn(
                f"the victim adapter {self.victim!r} picks {theirs} where {type(self.model).__name__}.predict picks {ours}: "
                "`action_changed` and the success rate are measured on the adapter's actions",
                RuntimeWarning,
                stacklevel=3,
            )


def _run_episode(env: gym.Env[Any, Any], agent: _Agent, episode: int, seed: int) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    agent.check_victim(info["clean_obs"])
    ret, length, attacks, changed, reached, targeted = 0.0, 0, 0, 0, 0, False
    norms: list[float] = []
    deviations: list[float] = []
    continuous = not agent.victim.discrete
    while True:
        record = info["attack"]
        action = agent(obs)
        if record["attacked"]:
            attacks += 1
            changed += int(bool(record["action_changed"]))
            norms.append(float(record["norm"]))
            reached += int(bool(record.get("success", False)))
            if continuous:
                clean = np.asarray(agent(info["clean_obs"]), dtype=np.float64)
                deviations.append(float(np.linalg.norm(np.asarray(action, dtype=np.float64) - clean)))
        targeted = targeted or "target" in record
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        length += 1
        if terminated or truncated:
            break
    return {
        "episode": episode,
        "seed": seed,
        "return": ret,
        "length": length,
        "attacks": attacks,
        "action_changed": changed,
        "success_rate": changed / attacks if attacks else None,
        "norm_mean": float(np.mean(norms)) if norms else 0.0,
        "norm_max": float(np.max(norms)) if norms else 0.0,
        "target_reached": reached if targeted else None,
        "action_deviation": (float(np.mean(deviations)) if deviations else 0.0) if continuous else None,
    }


def evaluate(
    model: Any,
    env_id: str,
    attack: str = "none",
    eps: float | None = None,
    episodes: int = 50,
    seed: int = 0,
    t_adv: int | None = None,
    norm: str = "linf",
    vec_normalize: Any = None,
    attack_kwargs: dict[str, Any] | None = None,
    beta: float | None = None,
    budget: float | None = None,
    m: int | None = None,
    n: int | None = None,
    delta: float | None = None,
    max_sequences: int | None = None,
    damage: str | None = None,
    adversary: Any = None,
    adversary_algo: Any = None,
    adversary_mode: str = "auto",
    env_kwargs: dict[str, Any] | None = None,
    out: str | None = None,
    progress: bool = False,
    algo: str | None = None,
    repeat: int = 0,
) -> EvalResult:
    """Runs ``episodes`` seeded episodes of ``model`` on ``env_id`` under ``attack`` and measures them.

    Args:
        model: a trained SB3 model (DQN, PPO, A2C, SAC, TD3 or a subclass such as RAD-DRN / RAD-PPO),
            or a :class:`~rad_wrappers.sb3.RadDRNUtility`.
        env_id: the Gymnasium id (highway-env and ale-py ids are registered on demand).
        attack: one of :data:`ATTACKS`. ``random``/``fgsm``/``pgd``/``mad``/``policy`` perturb every
            ``t_adv``-th step (``ObservationAttack`` with ``Every(t_adv)``); ``timed`` is ``TimedAttack``
            and ``critical`` ``CriticalPoint``, both driving a targeted ``PGD``; ``none`` perturbs nothing.
        eps: the radius, in the space the policy sees (normalised under ``vec_normalize``; [0, 1] units for pixels);
            ``None``: 3/255, or for ``policy`` the eps in the adversary's ``adversary.json``.
        episodes: how many episodes; episode ``i`` is reset with seed ``seed + i``.
        seed: the first episode's seed, also the seed of the attack's draws.
        t_adv: attack interval; ``None``: :func:`default_t_adv` (2 highway, 5 Atari, else 1).
        norm: ``"linf"`` or ``"l2"``.
        vec_normalize: the ``VecNormalize`` (or its saved ``.pkl`` path) the model was trained under.
        attack_kwargs: further arguments of the attack class (``steps``, ``sgld_noise``, ``objective``, ...).
        beta, budget: ``timed``: attack where the preference ``≥ beta``, or the top ``budget`` share of steps
            (default: ``budget=0.25``).
        m, n, delta, max_sequences: ``critical``: horizon, forced steps, damage threshold, sequences per plan
            (defaults of :class:`~rad_wrappers.attack_wrappers.CriticalPoint`).
        damage: ``critical``: the damage metric, a name of :data:`~rad_wrappers.attack_wrappers.DAMAGES`
            (default ``"auto"``); the critic's reward scale comes from ``vec_normalize``.
        adversary, adversary_algo, adversary_mode: ``policy``: the SB3 adversary (a model, a saved path or a
            :class:`~rad_wrappers.attacks.PolicyAttack`), its algorithm, and its kind (``"neighbourhood"``,
            ``"continuous"``, ``"director"``, the aliases ``"index"``/``"delta"``, or ``"auto"``). A path with the
            ``adversary.json`` of ``rad attack-train`` beside it supplies all three and eps, norm and offsets;
            otherwise ``"auto"`` picks by the action space and the algorithm defaults to ``"dqn"``.
        env_kwargs: keyword arguments of ``gym.make``.
        out: a folder to write ``<stem>.json`` and ``<stem>.csv`` into (:meth:`EvalResult.write`); ``None``: none.
        progress: show a tqdm bar on stderr.
        algo: the name recorded in ``config`` (default: the model's class name in lower case).
        repeat: which repeat of the same episode seeds this is (the protocol's repeats): repeat ``r``
            draws the attack's randomness from a seed derived from ``(seed, r)`` (:func:`repeat_seed`) and
            shifts the attacked phase of ``Every(t_adv)`` by ``r`` steps; repeat 0 is the plain evaluation.

    Returns:
        The :class:`EvalResult`.

    Raises:
        RadError: for an argument out of its domain; ``err.arg`` names it.

    Example:
        >>> import torch
        >>> from stable_baselines3 import PPO
        >>> from rad_wrappers.evaluate import evaluate
        >>> torch.set_num_threads(1)
        >>> model = PPO("MlpPolicy", "CartPole-v1", seed=0)   # a trained model in practice
        >>> result = evaluate(model, "CartPole-v1", attack="fgsm", eps=0.1, episodes=2, seed=0, t_adv=2)
        >>> [row["seed"] for row in result.rows], result.summary["episodes"]
        ([0, 1], 2)
        >>> result.summary["attacks"] == sum(row["attacks"] for row in result.rows)
        True
    """
    protocol = EvalProtocol(
        env_id, attack=attack, eps=eps, norm=norm, episodes=episodes, seed=seed, repeat=repeat, t_adv=t_adv,
        attack_kwargs=dict(attack_kwargs or {}), beta=beta, budget=budget, m=m, n=n, delta=delta, max_sequences=max_sequences,
        damage=damage, adversary_algo=adversary_algo, adversary_mode=adversary_mode, env_kwargs=dict(env_kwargs or {}),
    )  # fmt: skip
    return run_protocol(model, protocol, vec_normalize=vec_normalize, adversary=adversary, out=out, progress=progress, algo=algo)


def run_protocol(
    model: Any, protocol: EvalProtocol, vec_normalize: Any = None, adversary: Any = None, out: str | None = None,
    progress: bool = False, algo: str | None = None,
) -> EvalResult:
    """Runs the evaluation ``protocol`` (:class:`~rad_wrappers.harness.protocol.EvalProtocol`) of ``model``.

    ``vec_normalize`` (a ``VecNormalize`` or its ``.pkl`` path), ``adversary`` (``policy``: a model, a saved
    path or a :class:`~rad_wrappers.attacks.PolicyAttack`), ``out``, ``progress`` and ``algo`` are as in
    :func:`evaluate`, whose keyword arguments are the protocol's fields.
    """
    p = protocol
    if out is not None:
        check_output_dir(out, "out")  # before the episodes run, not after them
    env_id, attack, eps, norm, seed, repeat, t_adv = p.env_id, p.attack, p.eps, p.norm, p.seed, p.repeat, p.t_adv
    assert t_adv is not None  # EvalProtocol fills it in
    attack_seed = repeat_seed(seed, repeat)
    attack_kwargs = p.attack_kwargs
    if isinstance(vec_normalize, (str, os.PathLike)):
        vec_normalize = load_vec_normalize(str(vec_normalize))
    from rad_wrappers.victims import from_sb3

    victim = from_sb3(model, vec_normalize=vec_normalize)
    base = make_env(env_id, model.observation_space, **p.env_kwargs)
    try:
        _check_env_fits(base, model, env_id)
        if attack == "policy":
            atk = _policy_attack(eps, norm, attack_seed, dict(attack_kwargs), adversary, p.adversary_algo, p.adversary_mode, victim.normalised)
            eps, norm = float(np.max(atk.eps)), atk.norm  # the adversary's own radius and norm when it brought them
        else:
            assert eps is not None  # EvalProtocol gives DEFAULT_EPS to every attack but policy
            atk = _build_attack(attack, eps, norm, attack_seed, dict(attack_kwargs))
        options: dict[str, Any] = {"beta": p.beta, "budget": p.budget, "m": p.m, "n": p.n, "delta": p.delta, "max_sequences": p.max_sequences}
        if attack == "critical":
            from rad_wrappers.attack_wrappers.critical import critic_reward_scale

            options.update(damage=p.damage, reward_scale=critic_reward_scale(vec_normalize))
        env = _wrap(base, victim, atk, attack, t_adv, attack_seed, options, phase=repeat)
        agent = _Agent(model, victim)
        rows = []
        from tqdm import tqdm  # type: ignore[import-untyped]

        with tqdm(total=p.episodes, desc=f"{env_id} {attack}", unit="ep", disable=not progress, file=sys.stderr) as bar:
            for i in range(p.episodes):
                rows.append(_run_episode(env, agent, i, seed + i))
                bar.set_postfix(ret=f"{rows[-1]['return']:.1f}", attacks=rows[-1]["attacks"])
                bar.update()
    finally:
        base.close()
    config = {
        "env_id": env_id,
        "algo": algo or type(model).__name__.lower(),
        "attack": attack,
        "eps": eps if attack != "none" else 0.0,
        "norm": norm,
        "t_adv": t_adv,
        "episodes": p.episodes,
        "seed": seed,
        "repeat": repeat,
        "normalised": bool(victim.normalised),
        "attack_kwargs": {k: _jsonable(v) for k, v in attack_kwargs.items()},
        "options": {k: v for k, v in options.items() if v is not None},
        "date": datetime.date.today().isoformat(),
    }
    result = EvalResult(config=config, rows=rows, summary=_summary(rows))
    if out is not None:
        result.write(out)
    return result


def repeat_seed(seed: int, repeat: int) -> int:
    """The seed of the attack's draws in repeat ``repeat`` of an evaluation seeded ``seed``: ``seed`` itself
    for repeat 0 (the plain evaluation), else one derived from ``(seed, repeat)``."""
    if repeat == 0:
        return int(seed)
    from rad_wrappers.attacks.base import derive_seed

    return derive_seed(int(seed), _REPEAT_TAG, int(repeat)) % (2**63)


#: The tag of :func:`repeat_seed`'s derivation (apart from the attacks' own tags).
_REPEAT_TAG = 0x5E9EA7


def _jsonable(value: Any) -> Any:
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return value.tolist()
    return repr(value)


# -- the command --------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """``rad eval``: prints the summary, writes the files; bad input exits with status 2 and names the option
    (the parser is :func:`rad_wrappers.cli.build_parser` ``("eval")``)."""
    from rad_wrappers.cli import run

    return run("eval", argv)


if __name__ == "__main__":
    sys.exit(main())
