"""Training carries over: a DQN trained on rad/highway-fast-v0 scores the same on highway-fast-v0.

The CI-sized run of ``python -m rad_wrappers.bench.twin_transfer`` (full counts: docs/benchmarks.md):
a DQN trained by ``rad train``'s recipe on the Rust twin for 1 500 steps (1 300 of them learning),
evaluated with ``rad eval``'s protocol on both ids in the exact tier (numpy's AVX-512 kernels off),
must give every episode the same return and length on both.
"""

from __future__ import annotations

import json

import pytest

from rad_wrappers.bench import twin_transfer


@pytest.fixture(scope="module")
def twin_dqn(tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("twin-transfer")
    return str(twin_transfer.trained(twin_transfer.TWIN_ID, 1500, 0, out))


def test_twin_trained_dqn_scores_the_same_on_highway_env_episode_by_episode(twin_dqn: str) -> None:
    r = twin_transfer.compare(twin_dqn, episodes=10)
    assert r["mismatches"] == [], r
    returns = [ret for ret, _ in r["twin"]]
    lengths = [n for _, n in r["twin"]]
    # Real episodes: they end at different steps (crashes or the 30 s limit) and score differently.
    assert len(set(lengths)) > 1 or len(set(returns)) > 1, r
    assert all(n >= 1 for n in lengths)


def test_the_twin_trained_run_is_reproducible(twin_dqn: str, tmp_path) -> None:
    again = twin_transfer.trained(twin_transfer.TWIN_ID, 1500, 0, tmp_path)
    a = twin_transfer.episodes_exact(twin_dqn, twin_transfer.TWIN_ID, 3, 1000)
    b = twin_transfer.episodes_exact(str(again), twin_transfer.TWIN_ID, 3, 1000)
    assert a == b
    assert json.loads((tmp_path / "rad_highway-fast-v0-dqn-1500-s0" / "config.json").read_text())["env"] == twin_transfer.TWIN_ID
