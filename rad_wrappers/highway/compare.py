"""Side-by-side runs of highway-env and the Rust twin, compared step by step.

Tiers:

- ``exact``: from the same ``reset(seed)``, with a seeded action policy, observation, reward,
  ``terminated``, ``truncated``, ``info`` and every vehicle's state (:func:`~rad_wrappers.highway.
  state.export_state` against ``HighwaySim.get_state()``) agree bit for bit on every step. numpy's
  AVX-512 kernels differ from libm, and OpenBLAS's ``ddot`` of two 2-vectors is fused
  (``fma(a1, b1, a0 * b0)``) on its SkylakeX kernel but not on its Haswell one, so this tier runs
  with :data:`EXACT_ENV` (``NPY_DISABLE_CPU_FEATURES="AVX512_SPR AVX512_ICL X86_V4"``,
  ``OPENBLAS_CORETYPE=Haswell``) set before numpy is imported: the CLI re-executes itself in a
  subprocess with it set. It then holds on any x86-64 CPU with AVX2 and FMA, Intel or AMD.
- ``default``: numpy as it comes; ``|Δobs| <= 1e-6`` and the same termination and episode length in
  at least 99 % of the episodes.
- ``reset``: the initial scenes of seeds ``seed .. seed + episodes - 1`` are equal bit for bit.

With ``--from-state`` each episode instead starts from a state copied mid-episode out of
highway-env by :func:`~rad_wrappers.highway.from_highway_env`.

Example::

    python -m rad_wrappers.highway.compare --env highway-fast-v0 --episodes 200 --tier exact

prints a summary (episodes, steps, mismatches, the first divergence) and exits 1 on a mismatch.

highway-env's intersection-v0 sets ``IDMVehicle.DISTANCE_WANTED``, ``COMFORT_ACC_MAX`` and
``COMFORT_ACC_MIN`` on the class when it is made (and at each reset), for the whole process: a
highway-env env of another id made later in the same process drives with them, while a twin of
that id keeps highway-env's defaults (each twin carries its id's constants, and the state's
``idm``). Compare one id per process, as the CLI does; a twin made by ``from_highway_env`` takes
the constants in effect from the copied state.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

EXACT_ENV = {"NPY_DISABLE_CPU_FEATURES": "AVX512_SPR AVX512_ICL X86_V4", "OPENBLAS_CORETYPE": "Haswell"}
"""The environment of the exact tier: numpy's AVX-512 dispatch off, so its tan, arctan, arcsin,
arctan2, exp and power are libm's, as Rust's; and OpenBLAS pinned to its Haswell kernels, whose
``np.dot`` of 2-vectors is ``a0 * b0 + a1 * b1`` as the twin's (OpenBLAS picks SkylakeX's fused
``ddot`` on AVX-512 CPUs by default, so without the pin the last bits depend on the CPU)."""

POLICIES = ("random", "crash", "mixed")
"""Action policies: uniform; crash-heavy (mostly FASTER, with lane changes); alternating."""

# index -> probability for the 5 DiscreteMetaAction actions (LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER)
_CRASH_MIX = (0.2, 0.05, 0.2, 0.5, 0.05)
# the same for the 3 longitudinal-only ones (SLOWER, IDLE, FASTER; intersection-v0)
_CRASH_MIX_LONGI = (0.1, 0.15, 0.75)


@dataclass
class Report:
    """What a comparison found."""

    env_id: str
    tier: str
    episodes: int = 0
    steps: int = 0
    mismatched_episodes: int = 0
    same_outcome: int = 0
    max_obs_diff: float = 0.0
    first_divergence: str | None = None
    seconds: float = 0.0
    details: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether the tier's criterion holds."""
        if self.tier == "default":
            return self.max_obs_diff <= 1e-6 and self.same_outcome >= 0.99 * self.episodes
        return self.mismatched_episodes == 0

    def summary(self) -> str:
        lines = [
            f"env={self.env_id} tier={self.tier} episodes={self.episodes} steps={self.steps} "
            f"mismatched_episodes={self.mismatched_episodes} same_termination_and_length={self.same_outcome}/"
            f"{self.episodes} max|dobs|={self.max_obs_diff:.3g} time={self.seconds:.1f}s -> "
            f"{'OK' if self.ok else 'FAIL'}"
        ]
        if self.first_divergence:
            lines.append(f"first divergence: {self.first_divergence}")
        return "\n".join(lines)


def _bits_equal(a: Any, b: Any) -> bool:
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    return bool(np.array_equal(a.view(np.uint8), b.view(np.uint8)))


def _float_same(a: Any, b: Any) -> bool:
    import numpy as np

    a, b = float(a), float(b)
    return (a == b and np.signbit(a) == np.signbit(b)) or (a != a and b != b)


def _diff_state(s1: dict[str, Any], s2: dict[str, Any]) -> str:
    from rad_wrappers.highway.state import normalize, states_equal

    n1, n2 = normalize(s1), normalize(s2)
    for k in n1:
        if k == "vehicles" and isinstance(n2.get(k), list):
            if len(n1[k]) != len(n2[k]):
                return f"vehicles: {len(n1[k])} vs {len(n2[k])}"
            for j, (a, b) in enumerate(zip(n1[k], n2[k])):
                for kk in a:
                    if not states_equal({"x": a[kk]}, {"x": b.get(kk)}):
                        return f"vehicles[{j}].{kk}: highway-env {a[kk]!r} twin {b.get(kk)!r}"
        elif not states_equal({"x": n1[k]}, {"x": n2.get(k)}):
            return f"{k}: highway-env {n1[k]!r} twin {n2.get(k)!r}"
    extra = set(n2) - set(n1)
    return f"keys only in the twin's state: {sorted(extra)}" if extra else "?"


def _compare_info(i1: dict[str, Any], i2: dict[str, Any], exact: bool, skip_action: bool) -> str | None:
    import numpy as np

    keys = set(i1) | set(i2)
    if skip_action:
        keys.discard("action")
    for k in sorted(keys):
        if k not in i1 or k not in i2:
            return f"info key {k!r} only in {'highway-env' if k in i1 else 'the twin'}"
        a, b = i1[k], i2[k]
        if k == "rewards":
            if set(a) != set(b):
                return f"info['rewards'] keys {sorted(a)} vs {sorted(b)}"
            for r in a:
                if skip_action and r == "lane_change_reward":
                    continue  # computed from that unseeded reset action (merge, roundabout)
                if not (_float_same(a[r], b[r]) if exact else abs(float(a[r]) - float(b[r])) <= 1e-6):
                    return f"info['rewards'][{r!r}]: highway-env {float(a[r])!r} twin {float(b[r])!r}"
        elif isinstance(a, (bool,)) or k == "crashed":
            if bool(a) != bool(b):
                return f"info[{k!r}]: highway-env {a!r} twin {b!r}"
        elif k == "action":
            if int(a) != int(b):
                return f"info['action']: highway-env {a!r} twin {b!r}"
        elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
            # intersection's per-agent agents_rewards / agents_terminated (tuples in highway-env)
            if len(a) != len(b):
                return f"info[{k!r}]: highway-env {a!r} twin {b!r}"
            for x, y in zip(a, b):
                if isinstance(x, (bool, np.bool_)) or isinstance(y, (bool, np.bool_)):
                    same = bool(x) == bool(y)
                else:
                    same = _float_same(x, y) if exact else abs(float(x) - float(y)) <= 1e-6
                if not same:
                    return f"info[{k!r}]: highway-env {a!r} twin {b!r}"
        elif isinstance(a, (int, float)) or hasattr(a, "dtype"):
            try:
                fa, fb = float(a), float(b)
            except TypeError:
                if str(a) != str(b):
                    return f"info[{k!r}]: highway-env {a!r} twin {b!r}"
                continue
            if not (_float_same(fa, fb) if exact else abs(fa - fb) <= 1e-6):
                return f"info[{k!r}]: highway-env {fa!r} twin {fb!r}"
        elif str(a) != str(b):
            return f"info[{k!r}]: highway-env {a!r} twin {b!r}"
    return None


class _Policy:
    def __init__(self, kind: str, n_actions: int, seed: int, episode: int) -> None:
        import numpy as np

        self.rng = np.random.default_rng([seed, episode, 7])
        if kind == "mixed":
            kind = "random" if episode % 2 == 0 else "crash"
        mixes = {5: _CRASH_MIX, 3: _CRASH_MIX_LONGI}
        self.p = list(mixes[n_actions]) if kind == "crash" and n_actions in mixes else None
        self.n = n_actions

    def __call__(self) -> int:
        return int(self.rng.choice(self.n, p=self.p))


def _make_highway(env_id: str, config: dict[str, Any] | None) -> Any:
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the ids)

    return gym.make(env_id, config=config) if config else gym.make(env_id)


def compare(
    env_id: str = "highway-fast-v0",
    episodes: int = 10,
    tier: str = "exact",
    seed: int = 0,
    policy: str = "mixed",
    config: dict[str, Any] | None = None,
    from_state: bool = False,
    check_state: bool = True,
    max_steps: int | None = None,
) -> Report:
    """Runs ``episodes`` side by side and returns the :class:`Report` (see the module docs).

    ``tier="exact"`` needs numpy's AVX-512 dispatch off in this process (:data:`EXACT_ENV`);
    use :func:`run_subprocess` from a process that has numpy loaded without it.
    """
    import numpy as np

    from rad_wrappers._core import HighwaySim
    from rad_wrappers.highway.state import export_state, states_equal

    if tier not in ("exact", "default", "reset"):
        raise ValueError(f"tier must be exact, default or reset, got {tier!r}")
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    exact = tier != "default"
    rep = Report(env_id, tier)
    t0 = time.perf_counter()
    env = _make_highway(env_id, config)
    sim = HighwaySim(env_id, config)
    for ep in range(episodes):
        s = seed + ep
        rep.episodes += 1
        o1, i1 = env.reset(seed=s)
        pol = _Policy(policy, int(env.action_space.n), seed, ep)
        twin: Any = sim
        if from_state and tier != "reset":
            from rad_wrappers.highway.state import from_highway_env

            warm = int(pol.rng.integers(1, 12))
            done = False
            for _ in range(warm):
                o1, _, term, trunc, i1 = env.step(pol())
                if term or trunc:
                    done = True
                    break
            if done:
                o1, i1 = env.reset(seed=s)
            twin = from_highway_env(env)
            o2, i2 = o1, i1  # the copy point: compared through the states below
        else:
            o2, i2 = sim.reset(s)
        problem = _check_step(rep, env, twin, o1, o2, i1, i2, exact, check_state, True, export_state, states_equal)
        if problem is None and tier != "reset":
            length = 0
            while True:
                a = pol()
                o1, r1, t1, u1, i1 = env.step(a)
                o2, r2, t2, u2, i2 = twin.step(a)
                length += 1
                rep.steps += 1
                problem = _check_step(rep, env, twin, o1, o2, i1, i2, exact, check_state, False, export_state, states_equal)
                if problem is None:
                    if not (_float_same(r1, r2) if exact else abs(float(r1) - float(r2)) <= 1e-6):
                        problem = f"reward: highway-env {float(r1)!r} twin {float(r2)!r}"
                    elif bool(t1) != bool(t2) or bool(u1) != bool(u2):
                        problem = f"terminated/truncated: highway-env {t1}/{u1} twin {t2}/{u2}"
                if problem is not None:
                    problem = f"step {length}: {problem}"
                    if not exact:
                        # default tier: play both to their ends for the outcome statistic
                        problem = _finish_default(rep, env, twin, pol, t1 or u1, t2 or u2, problem)
                    break
                if t1 or u1 or (max_steps is not None and length >= max_steps):
                    rep.same_outcome += 1
                    break
        elif problem is None:
            rep.same_outcome += 1
        if problem is not None:
            rep.mismatched_episodes += 1
            detail = f"episode {ep} (seed {s}, policy {policy}{', from state' if from_state else ''}): {problem}"
            rep.details.append(detail)
            if rep.first_divergence is None:
                rep.first_divergence = detail
    rep.seconds = time.perf_counter() - t0
    env.close()
    return rep


def _finish_default(rep: Report, env: Any, twin: Any, pol: _Policy, done1: bool, done2: bool, problem: str) -> str:
    """Plays both on (same actions) after a default-tier difference; counts equal outcomes."""
    n1 = n2 = 0
    while not (done1 and done2):
        a = pol()
        if not done1:
            _, _, t, u, _ = env.step(a)
            n1 += 1
            done1 = bool(t or u)
        if not done2:
            _, _, t, u, _ = twin.step(a)
            n2 += 1
            done2 = bool(t or u)
        if n1 > 10000 or n2 > 10000:
            break
    if n1 == n2:
        rep.same_outcome += 1
    return problem


def _check_step(
    rep: Report,
    env: Any,
    twin: Any,
    o1: Any,
    o2: Any,
    i1: dict[str, Any],
    i2: dict[str, Any],
    exact: bool,
    check_state: bool,
    is_reset: bool,
    export_state: Any,
    states_equal: Any,
) -> str | None:
    import numpy as np

    o1, o2 = np.asarray(o1), np.asarray(o2)
    if o1.shape != o2.shape:
        return f"obs shape {o1.shape} vs {o2.shape}"
    with np.errstate(invalid="ignore"):
        diff = float(np.nanmax(np.abs(o1.astype(np.float64) - o2.astype(np.float64)))) if o1.size else 0.0
    if not np.array_equal(np.isnan(o1), np.isnan(o2)):
        diff = float("inf")
    rep.max_obs_diff = max(rep.max_obs_diff, diff)
    if exact and not _bits_equal(o1, o2):
        idx = np.argwhere(o1.view(np.uint32) != o2.view(np.uint32))[0]
        return f"obs{tuple(int(i) for i in idx)}: highway-env {o1[tuple(idx)]!r} twin {o2[tuple(idx)]!r}"
    if not exact and diff > 1e-6:
        return f"max |dobs| = {diff:.3g}"
    # highway-env's reset info["action"] is a sample of an unseeded space: neither it nor the reward
    # terms computed from it are compared
    p = _compare_info(i1, i2, exact, skip_action=is_reset)
    if p is not None:
        return p
    if exact and check_state:
        s1 = export_state(env)
        s2 = twin.get_state()
        if not states_equal(s1, s2):
            return "state " + _diff_state(s1, s2)
    return None


def run_subprocess(args: list[str], timeout: float | None = None) -> subprocess.CompletedProcess[str]:
    """Runs ``python -m rad_wrappers.highway.compare <args>`` in a child with :data:`EXACT_ENV` set."""
    env = {**os.environ, **EXACT_ENV, "RAD_HIGHWAY_COMPARE_CHILD": "1"}
    return subprocess.run(
        [sys.executable, "-m", "rad_wrappers.highway.compare", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docs); returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.highway.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="highway-fast-v0", help="highway-env id")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--tier", choices=("exact", "default", "reset"), default="exact")
    p.add_argument("--seed", type=int, default=0, help="first reset seed (episode i uses seed + i)")
    p.add_argument("--policy", choices=POLICIES, default="mixed")
    p.add_argument("--from-state", action="store_true", help="start each episode from a mid-episode copy")
    p.add_argument("--config", default=None, help="config overrides as JSON")
    p.add_argument("--no-state", action="store_true", help="skip the per-step vehicle state comparison")
    p.add_argument("--max-steps", type=int, default=None, help="cap each episode's length")
    ns = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    missing = [k for k, v in EXACT_ENV.items() if os.environ.get(k) != v]
    if ns.tier in ("exact", "reset") and missing:
        if os.environ.get("RAD_HIGHWAY_COMPARE_CHILD"):
            print(f"the exact tier needs {' and '.join(f'{k}={EXACT_ENV[k]!r}' for k in missing)} set before numpy loads", file=sys.stderr)
            return 2
        child = run_subprocess(list(argv))
        sys.stdout.write(child.stdout)
        sys.stderr.write(child.stderr)
        return child.returncode
    config = json.loads(ns.config) if ns.config else None
    rep = compare(
        ns.env,
        ns.episodes,
        ns.tier,
        ns.seed,
        ns.policy,
        config,
        from_state=ns.from_state,
        check_state=not ns.no_state,
        max_steps=ns.max_steps,
    )
    print(rep.summary())
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
