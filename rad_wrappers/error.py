"""Typed errors of rad-wrappers.

Every error raised for bad input is a :class:`RadError` that also subclasses
:class:`ValueError` or :class:`TypeError`, so ``except ValueError`` keeps
working. Each carries ``arg``, the name of the offending argument, and its
message says how to fix it. The Rust core raises the same classes.
"""

from __future__ import annotations

__all__ = [
    "RadError",
    "InvalidArgumentError",
    "ShapeError",
    "UnknownChoiceError",
    "ObservationOutOfBoundsError",
    "DtypeError",
    "SpaceNotSupportedError",
    "OracleError",
    "UnsupportedConfigError",
    "InternalError",
]


class RadError(Exception):
    """Base class of every rad-wrappers error.

    Args:
        message: what went wrong and how to fix it.
        arg: the name of the argument at fault, if any.
    """

    def __init__(self, message: str, arg: str | None = None) -> None:
        super().__init__(message)
        self.arg = arg


class InvalidArgumentError(RadError, ValueError):
    """A value outside its domain: negative or NaN ``eps``, ``k < 1``, NaN observations."""


class ShapeError(RadError, ValueError):
    """An array of the wrong shape (observations, per-feature ``eps``, oracle output)."""


class UnknownChoiceError(RadError, ValueError):
    """A name that is not one of the accepted choices (``norm``, ``mode``, ``output``)."""


class ObservationOutOfBoundsError(RadError, ValueError):
    """An observation outside the bounds of the space its neighbourhood is drawn in."""


class DtypeError(RadError, TypeError):
    """An array of a dtype the call cannot take."""


class SpaceNotSupportedError(RadError, TypeError):
    """An observation or action space the component cannot serve."""


class OracleError(RadError, ValueError):
    """A reward oracle that returned the wrong shape or non-finite rewards, or cannot serve an env."""


class UnsupportedConfigError(RadError, ValueError):
    """A highway-env config key or value the Rust twin does not implement; ``arg`` is the key path
    (``"observation.type"``). Use highway-env itself for that config, or drop the key."""


class InternalError(RadError, RuntimeError):
    """A bug inside rad-wrappers (a Rust panic caught at the boundary). Please report it."""
