"""The catalogue of named rail conditions: the paper's eight creep curves C_A-C_H and the physical contaminants
(dry, wet, damp, ice, oil, leaves, sanded, Polach's dry and wet sets), each with its description and source.

The catalogue's exponential curves share one shape scaled to their peak (CATALOGUE_* below); the curve
families themselves live in :mod:`wheelrail_env.physics.creep`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UnknownConditionError
from .creep import CreepCurve, ExponentialCurve, PolachCurve, polach_stiffness

#: Saturation creepage shared by the catalogue's exponential curves, -. A common peak location makes the
#: initial slope proportional to the peak adhesion: about 195 (11.4 MN at a 58.8 kN wheel load, Kalker's
#: f11 for such a contact) for mu = 0.40, falling with contamination as Polach's kA reduction does.
CATALOGUE_PEAK_CREEPAGE = 0.01
#: Falling law of the catalogue's curves: adhesion falls towards half of mu_s, e-folding over 10 % creepage,
#: which puts the adhesion at 100 % creepage at about 53 % of the peak, as Polach's dry curve (0.22 / 0.41).
CATALOGUE_FALL_RATIO = 0.5
CATALOGUE_FALL_RATE = 10.0


@dataclass(frozen=True)
class RailCondition:
    """A named rail condition: its creep curve, a description and where its adhesion level comes from."""

    name: str
    curve: CreepCurve
    description: str
    source: str


def _catalogue_curve(name: str, peak_adhesion: float) -> ExponentialCurve:
    return ExponentialCurve.from_peak(peak_adhesion, CATALOGUE_PEAK_CREEPAGE, CATALOGUE_FALL_RATIO,
                                      CATALOGUE_FALL_RATE, name)


_PAPER = "Seed paper, Table 1 and Fig. 10 (peak adhesion); curve shape: see CATALOGUE_* constants"
_NOMINAL_POLACH_STIFFNESS = polach_stiffness(58.84e3)  # the default wheelset's normal load, see params.py

_CONDITIONS = [
    RailCondition("C_A", _catalogue_curve("C_A", 0.40), "paper's curve C_A: peak adhesion 0.40", _PAPER),
    RailCondition("C_B", _catalogue_curve("C_B", 0.20), "paper's curve C_B: peak adhesion 0.20", _PAPER),
    RailCondition("C_C", _catalogue_curve("C_C", 0.10), "paper's curve C_C: peak adhesion 0.10", _PAPER),
    RailCondition("C_D", _catalogue_curve("C_D", 0.05), "paper's curve C_D: peak adhesion 0.05", _PAPER),
    RailCondition("C_E", _catalogue_curve("C_E", 0.35), "paper's curve C_E: peak adhesion 0.35", _PAPER),
    RailCondition("C_F", _catalogue_curve("C_F", 0.25), "paper's curve C_F: peak adhesion 0.25", _PAPER),
    RailCondition("C_G", _catalogue_curve("C_G", 0.15), "paper's curve C_G: peak adhesion 0.15", _PAPER),
    RailCondition("C_H", _catalogue_curve("C_H", 0.03), "paper's curve C_H: peak adhesion 0.03", _PAPER),
    RailCondition("dry", _catalogue_curve("dry", 0.30), "clean dry rail (typical 0.25-0.40)",
                  "Olofsson & Lewis, 'Tribology of the wheel-rail contact', Handbook of Railway Vehicle "
                  "Dynamics ch. 5 (2006); RSSB adhesion guidance"),
    RailCondition("wet", _catalogue_curve("wet", 0.18), "rail wetted by rain (typical 0.10-0.20)",
                  "Olofsson & Lewis (2006); Hardwick, Lewis & Olofsson, Proc. IMechE F 228 (2014) (wet "
                  "twin-disc reference about 0.2)"),
    RailCondition("damp", _catalogue_curve("damp", 0.08),
                  "damp rail with oxide paste, the 'wet-rail phenomenon' (below 0.10)",
                  "Hardwick, Lewis & Olofsson, 'Low adhesion due to oxide formation in the presence of "
                  "salt', Proc. IMechE F 228 (2014) 887; Beagley, Wear 36 (1976)"),
    RailCondition("ice", _catalogue_curve("ice", 0.12), "ice or compacted snow (typical 0.05-0.15)",
                  "Olofsson & Lewis (2006), survey of winter adhesion"),
    RailCondition("oil", _catalogue_curve("oil", 0.07), "oil or grease on the railhead (typical 0.05-0.10)",
                  "Olofsson & Lewis (2006)"),
    RailCondition("leaves", _catalogue_curve("leaves", 0.04),
                  "compressed wet leaf film (typical 0.01-0.05)",
                  "Olofsson & Sundvall, Proc. IMechE F 218 (2004); Arias-Cuevas, Li & Lewis, Wear 2010"),
    RailCondition("sanded", _catalogue_curve("sanded", 0.22),
                  "sand laid on a wet or leaf-contaminated rail (typical 0.15-0.25)",
                  "Arias-Cuevas, Li & Lewis, 'Investigating the lubricity and electrical insulation "
                  "caused by sanding in dry wheel-rail contacts', Tribology Letters 2010; Lewis & Masing 2006"),
    RailCondition("polach-dry",
                  PolachCurve(0.55, 0.40, 0.60, 1.00, 0.40, _NOMINAL_POLACH_STIFFNESS, "polach-dry"),
                  "Polach's dry-rail parameter set (speed-dependent: peak 0.41 at 20 m/s)",
                  "Polach, Wear 258 (2005) 992-1000, parameters for dry conditions"),
    RailCondition("polach-wet",
                  PolachCurve(0.30, 0.40, 0.20, 0.30, 0.10, _NOMINAL_POLACH_STIFFNESS, "polach-wet"),
                  "Polach's wet-rail parameter set (speed-dependent: peak 0.23 at 20 m/s)",
                  "Polach, Wear 258 (2005) 992-1000, parameters for wet conditions"),
]

#: Every named rail condition, by name.
RAIL_CONDITIONS: dict[str, RailCondition] = {condition.name: condition for condition in _CONDITIONS}
#: The paper's eight curves, in Table 1's order of falling adhesion.
PAPER_CURVES = ("C_A", "C_E", "C_F", "C_B", "C_G", "C_C", "C_D", "C_H")


def rail_condition(name: str) -> RailCondition:
    """The catalogue entry called ``name``; raises UnknownConditionError (a KeyError) listing valid names."""
    try:
        return RAIL_CONDITIONS[name]
    except (KeyError, TypeError):
        valid = ", ".join(RAIL_CONDITIONS)
        raise UnknownConditionError(f"unknown rail condition {name!r}; valid names: {valid}") from None


def creep_curve(name_or_curve: str | CreepCurve) -> CreepCurve:
    """The creep curve of a named condition, or the curve itself when one is given."""
    if isinstance(name_or_curve, CreepCurve):
        return name_or_curve
    return rail_condition(name_or_curve).curve
