"""Typed errors raised at wheelrail's boundaries.

Every error subclasses both :class:`WheelrailError` (so that callers can catch all of ours at once) and the
built-in exception a Python user would expect for that kind of mistake (``ValueError`` for bad values,
``KeyError`` for unknown names).
"""

from __future__ import annotations


class WheelrailError(Exception):
    """Base class of every error raised on purpose by wheelrail."""


class ParameterError(WheelrailError, ValueError):
    """A physical parameter is impossible (negative mass, NaN, zero speed...). The message names the field."""


class CurveFileError(ParameterError):
    """A creep-curve file cannot be read or describes an invalid curve. The message names the file, the curve
    (its index in the file's list and its name) and the problem."""


class UnknownConditionError(WheelrailError, KeyError):
    """A rail-condition name is not in the catalogue. The message lists the valid names."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want a readable sentence.
        return str(self.args[0]) if self.args else ""


class SpeedRangeError(WheelrailError, ValueError):
    """A forward speed lies outside the range where the plant's fixed-step integration is stable and valid."""


class InputShapeError(WheelrailError, ValueError):
    """An array argument has the wrong shape or holds NaN or infinite values."""


class DesignError(WheelrailError, ValueError):
    """A filter cannot be designed at the requested point: (A, C) not detectable, or no stabilising Riccati
    solution. The message names the design point and the offending mode."""


class InvalidSampleError(InputShapeError):
    """A sensor sample holds NaN or infinity and the consumer was asked to refuse such samples."""
