"""``rad bench``: the paper's protocol as one command (docs/bench.md).

Python::

    from rad_wrappers.suite import BenchArgs, run_bench
    summary = run_bench(BenchArgs(suite="classic", budget="smoke", out="runs/bench"))
    print(summary["files"]["table"])
"""

from rad_wrappers.suite.bench import BUDGET_CHOICES, BenchArgs, run_bench
from rad_wrappers.suite.budgets import BUDGETS, Budget
from rad_wrappers.suite.catalog import ATTACKS, METHODS, SUITES

__all__ = ["BenchArgs", "run_bench", "BUDGETS", "BUDGET_CHOICES", "Budget", "SUITES", "METHODS", "ATTACKS"]
