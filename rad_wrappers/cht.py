"""``rad cht``: RAD-CHT, agent and adversary levels trained in turn, then the cross-play matrix.

    rad cht --env rad/RiskyPath-v0 --agent rad-drn --levels 3 --out runs/cht-risky

Level 0 is a random agent and a random adversary; for ``k = 1..L`` the level-``k`` agent learns
the level-``k`` CCER against adversaries ``0..k−1`` (Poisson(``k − 1``) weights, one drawn per
episode), then the level-``k`` adversary learns to damage agents ``0..k−1`` with the same weights
(:class:`rad_wrappers.sb3.cht.CHT`). Every piece is saved as soon as it is trained; running the
same command again with the same ``--out`` resumes at the first unfinished piece. At the end the
cross-play table (every agent level against every adversary level, mean ± std env return) is
printed and written as ``crossplay.csv``, ``crossplay.md`` and ``crossplay.png``. See docs/cht.md.
"""

from __future__ import annotations

__all__ = ["main"]


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``rad cht`` (the parser is :func:`rad_wrappers.cli.build_parser` ``("cht")``)."""
    from rad_wrappers.cli import run

    run("cht", argv)


if __name__ == "__main__":
    main()
