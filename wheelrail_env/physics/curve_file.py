"""Creep-curve files: a set of creep curves in JSON, measured (tabulated) or parametric.

A curve file holds a non-empty JSON list; each entry is an object with a unique ``"name"`` and either the
measured points of a :class:`~wheelrail_env.physics.creep.TabulatedCurve`,

    {"name": "twin-disc wet", "creep": [0.001, 0.003, 0.01, 0.03, 0.1], "adhesion": [0.05, 0.11, 0.16, 0.15, 0.12]}

(creepage and adhesion coefficient, both dimensionless; (0, 0) is added when the first creepage is above 0),
or a parametric family and its parameters:

    {"name": "dry",        "model": "exponential-peak",
     "params": {"peak_adhesion": 0.3, "peak_creepage": 0.01, "fall_ratio": 0.5, "fall_rate": 10.0}}
    {"name": "exp",        "model": "exponential",
     "params": {"static_friction": 0.33, "slope_at_zero": 150.0, "fall_ratio": 0.5, "fall_rate": 10.0}}
    {"name": "polach-dry", "model": "polach",
     "params": {"mu0": 0.55, "fall_ratio": 0.4, "fall_rate": 0.6, "k_adhesion": 1.0, "k_slip": 0.4}}

Models: ``"polach"`` (:class:`~wheelrail_env.physics.creep.PolachCurve`; ``stiffness`` is optional and defaults to
``polach_stiffness(58.84e3)``, the nominal wheelset's contact), ``"exponential"``
(:class:`~wheelrail_env.physics.creep.ExponentialCurve`) and ``"exponential-peak"`` (``ExponentialCurve.from_peak``).
Every other parameter is required, and no other keys are allowed. A whole file:

    [
      {"name": "twin-disc wet", "creep": [0.001, 0.003, 0.01, 0.03, 0.1],
       "adhesion": [0.05, 0.11, 0.16, 0.15, 0.12]},
      {"name": "dry", "model": "exponential-peak",
       "params": {"peak_adhesion": 0.3, "peak_creepage": 0.01, "fall_ratio": 0.5, "fall_rate": 10.0}}
    ]

:func:`load_curves` reads such a file (or the already-parsed list) and raises :class:`CurveFileError` naming the
file, the entry (``curves[index]`` and its name) and the problem. :func:`curve_to_json` writes a curve back as
an entry (tabulated, exponential and Polach curves), so that results can record the curve set they ran on:
``json.dump([curve_to_json(c) for c in curves], file)`` gives a file ``load_curves`` reads back to equal curves.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable

from .._files import read_json
from ..errors import CurveFileError, ParameterError
from .creep import (
    MAX_CREEPAGE,
    MIN_PEAK_CREEPAGE,
    CreepCurve,
    ExponentialCurve,
    PolachCurve,
    TabulatedCurve,
    polach_stiffness,
)

_TABLE_KEYS = ("creep", "adhesion")
_MODEL_KEYS = ("model", "params")


def _exponential_peak(peak_adhesion: float, peak_creepage: float, fall_ratio: float, fall_rate: float,
                      name: str) -> ExponentialCurve:
    return ExponentialCurve.from_peak(peak_adhesion, peak_creepage, fall_ratio, fall_rate, name)


def _polach(mu0: float, fall_ratio: float, fall_rate: float, k_adhesion: float, k_slip: float, name: str,
            stiffness: float | None = None) -> PolachCurve:
    if stiffness is None:
        stiffness = polach_stiffness(58.84e3)  # the nominal wheelset's normal load, see params.py
    return PolachCurve(mu0, fall_ratio, fall_rate, k_adhesion, k_slip, stiffness, name)


#: Parametric models: name -> (builder, required parameters, optional parameters).
MODELS: dict[str, tuple[Callable[..., CreepCurve], tuple[str, ...], tuple[str, ...]]] = {
    "polach": (_polach, ("mu0", "fall_ratio", "fall_rate", "k_adhesion", "k_slip"), ("stiffness",)),
    "exponential": (ExponentialCurve, ("static_friction", "slope_at_zero", "fall_ratio", "fall_rate"), ()),
    "exponential-peak": (_exponential_peak, ("peak_adhesion", "peak_creepage", "fall_ratio", "fall_rate"), ()),
}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Entry:
    """Raises CurveFileError for one entry of one file, with the file, index and name in the message."""

    def __init__(self, source: str, index: int) -> None:
        self.source, self.index = source, index
        self.name: str | None = None

    def fail(self, problem: str) -> CurveFileError:
        label = f"{self.name!r}" if self.name is not None else "(no name)"
        return CurveFileError(f"{self.source}: curves[{self.index}] {label}: {problem}")


def _read(path: str | os.PathLike) -> tuple[Any, str]:
    source = os.fspath(path)
    return read_json(source, CurveFileError, "curve file"), source


def _numbers(entry: _Entry, key: str, values: Any) -> list[float]:
    if not isinstance(values, list) or not all(_is_number(value) for value in values):
        raise entry.fail(f"{key!r} must be a list of numbers, got {values!r}")
    return [float(value) for value in values]


def _curve(entry: _Entry, item: Any) -> CreepCurve:
    if not isinstance(item, dict):
        raise entry.fail(f"each curve must be a JSON object, got {type(item).__name__} {item!r}")
    if "name" not in item:
        raise entry.fail("missing 'name'")
    name = item["name"]
    if not isinstance(name, str) or not name:
        raise entry.fail(f"'name' must be a non-empty string, got {name!r}")
    entry.name = name
    tabulated = any(key in item for key in _TABLE_KEYS)
    parametric = any(key in item for key in _MODEL_KEYS)
    if tabulated and parametric:
        raise entry.fail("give either measured points ('creep' and 'adhesion') or a 'model' with 'params', not both")
    if not (tabulated or parametric):
        raise entry.fail("give either measured points ('creep' and 'adhesion') or a 'model' with 'params'")
    valid_keys = ("name", *(_TABLE_KEYS if tabulated else _MODEL_KEYS))
    unknown = [key for key in item if key not in valid_keys]
    if unknown:
        raise entry.fail(f"unknown keys {unknown}; valid keys for this curve: {', '.join(valid_keys)}")
    missing = [key for key in valid_keys if key not in item]
    if missing:
        raise entry.fail(f"missing {', '.join(repr(key) for key in missing)}")
    try:
        if tabulated:
            return TabulatedCurve(tuple(_numbers(entry, "creep", item["creep"])),
                                  tuple(_numbers(entry, "adhesion", item["adhesion"])), name)
        return _model(entry, item["model"], item["params"], name)
    except CurveFileError:
        raise
    except ParameterError as error:
        raise entry.fail(str(error)) from error


def _model(entry: _Entry, model: Any, params: Any, name: str) -> CreepCurve:
    if not isinstance(model, str) or model not in MODELS:
        raise entry.fail(f"unknown model {model!r}; valid models: {', '.join(MODELS)}")
    build, required, optional = MODELS[model]
    valid = ", ".join((*required, *(f"{key} (optional)" for key in optional)))
    if not isinstance(params, dict):
        raise entry.fail(f"'params' must be an object of the {model!r} parameters {valid}; got {params!r}")
    unknown = [key for key in params if key not in required + optional]
    if unknown:
        raise entry.fail(f"unknown {model!r} parameters {unknown}; valid parameters: {valid}")
    missing = [key for key in required if key not in params]
    if missing:
        raise entry.fail(f"missing {model!r} parameters {missing}; valid parameters: {valid}")
    for key, value in params.items():
        if not _is_number(value):
            raise entry.fail(f"parameter {key!r} must be a number, got {value!r}")
    return build(**{key: float(value) for key, value in params.items()}, name=name)


def load_curves(path_or_data: str | os.PathLike | list) -> tuple[CreepCurve, ...]:
    """The creep curves of a curve file (a path to JSON) or of its already-parsed list, in file order.

    The format is described in this module's docstring. Raises :class:`CurveFileError` (a ParameterError)
    naming the file, the entry's index and name, and the problem: an unreadable file or invalid JSON, a top
    level that is not a non-empty list, an entry that is not an object, a missing, non-string or repeated
    name, both or neither of measured points and a model, an unknown model or parameter, a missing parameter,
    a non-numeric value, or parameters the curve's constructor refuses.
    """
    if isinstance(path_or_data, (str, os.PathLike)):
        data, source = _read(path_or_data)
    else:
        data, source = path_or_data, "curve data"
    if not isinstance(data, (list, tuple)) or not data:
        raise CurveFileError(f"{source}: the top level must be a non-empty list of curves, got "
                             f"{type(data).__name__} {_short(data)}")
    curves: list[CreepCurve] = []
    seen: dict[str, int] = {}
    for index, item in enumerate(data):
        entry = _Entry(source, index)
        curve = _curve(entry, item)
        _check_plausible(entry, curve)
        if curve.name in seen:
            raise entry.fail(f"duplicate name: curves[{seen[curve.name]}] already has it")
        seen[curve.name] = index
        curves.append(curve)
    return tuple(curves)


#: The range a curve's peak adhesion must lie in, -: the tabulated points' own limit (the highest measured
#: wheel-rail adhesion, sanded dry rail, is about 0.6; Olofsson & Lewis 2006).
PEAK_ADHESION_RANGE = (1e-3, 2.0)
#: Speed (m/s) at which a speed-dependent curve's peak is checked.
CHECK_SPEED = 20.0


def _check_plausible(entry: _Entry, curve: CreepCurve) -> None:
    """CurveFileError unless the curve peaks at a creepage in [MIN_PEAK_CREEPAGE, MAX_CREEPAGE) with an adhesion
    in PEAK_ADHESION_RANGE: what a rail can be, and what the plant and the bank can represent."""
    creepage, adhesion = curve.peak(CHECK_SPEED if curve.speed_dependent else None)
    if not MIN_PEAK_CREEPAGE <= creepage < MAX_CREEPAGE:
        raise entry.fail(f"the curve peaks at creepage {creepage:.3g}, outside [{MIN_PEAK_CREEPAGE:g}, "
                         f"{MAX_CREEPAGE:g}): no rail saturates there")
    low, high = PEAK_ADHESION_RANGE
    if not low <= adhesion <= high:
        raise entry.fail(f"the curve's peak adhesion {adhesion:.4g} is outside [{low:g}, {high:g}]")


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def curve_to_json(curve: CreepCurve) -> dict:
    """The curve-file entry of ``curve`` (a JSON-ready dict) that :func:`load_curves` reads back to an equal curve.

    Tabulated curves give their knots (the (0, 0) knot included), exponential curves their four fields (model
    ``"exponential"``, whether or not they were built with ``from_peak``) and Polach curves their six fields.
    Raises CurveFileError for another kind of curve, or a parameter that JSON cannot hold (NaN, infinity).
    """
    if isinstance(curve, TabulatedCurve):
        entry: dict[str, object] = {"name": curve.name, "creep": list(curve.knot_creepage),
                                    "adhesion": list(curve.knot_adhesion)}
        values = [*curve.knot_creepage, *curve.knot_adhesion]
    elif isinstance(curve, (ExponentialCurve, PolachCurve)):
        model = "exponential" if isinstance(curve, ExponentialCurve) else "polach"
        build, required, optional = MODELS[model]
        params = {key: float(getattr(curve, key)) for key in (*required, *optional)}
        entry = {"name": curve.name, "model": model, "params": params}
        values = list(params.values())
    else:
        raise CurveFileError(f"curve {getattr(curve, 'name', curve)!r} of type {type(curve).__name__} has no "
                             "curve-file form (tabulated, exponential and Polach curves have)")
    if not all(math.isfinite(value) for value in values):
        raise CurveFileError(f"curve {curve.name!r} has a non-finite parameter, which JSON cannot hold")
    return entry
