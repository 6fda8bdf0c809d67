"""Claims of curve_file.py: every family loads from a list or a file, each malformed file is refused with a
message naming the file, the curve and the problem, and curve_to_json is load_curves' inverse."""

import json

import pytest

from wheelrail_env.errors import CurveFileError, ParameterError
from wheelrail_env.physics.conditions import RAIL_CONDITIONS
from wheelrail_env.physics.creep import CreepCurve, ExponentialCurve, PolachCurve, TabulatedCurve, polach_stiffness
from wheelrail_env.physics.curve_file import curve_to_json, load_curves

TABLE_ENTRY = {"name": "twin-disc wet", "creep": [0.001, 0.003, 0.01, 0.03, 0.1],
               "adhesion": [0.05, 0.11, 0.16, 0.15, 0.12]}
POLACH_PARAMS = {"mu0": 0.55, "fall_ratio": 0.4, "fall_rate": 0.6, "k_adhesion": 1.0, "k_slip": 0.4}
EXPONENTIAL_PARAMS = {"static_friction": 0.33, "slope_at_zero": 150.0, "fall_ratio": 0.5, "fall_rate": 10.0}
PEAK_PARAMS = {"peak_adhesion": 0.3, "peak_creepage": 0.01, "fall_ratio": 0.5, "fall_rate": 10}


def model(name, family, params):
    return {"name": name, "model": family, "params": params}


@pytest.mark.parametrize("entry,expected", [
    (TABLE_ENTRY, TabulatedCurve((0.001, 0.003, 0.01, 0.03, 0.1), (0.05, 0.11, 0.16, 0.15, 0.12), "twin-disc wet")),
    (model("p", "polach", {**POLACH_PARAMS, "stiffness": 120.0}), PolachCurve(0.55, 0.4, 0.6, 1.0, 0.4, 120.0, "p")),
    (model("e", "exponential", EXPONENTIAL_PARAMS), ExponentialCurve(0.33, 150.0, 0.5, 10.0, "e")),
    (model("dry", "exponential-peak", PEAK_PARAMS), ExponentialCurve.from_peak(0.3, 0.01, 0.5, 10.0, "dry")),
], ids=["tabulated", "polach", "exponential", "exponential-peak"])
def test_each_family_loads(entry, expected):
    assert load_curves([entry]) == (expected,)


def test_polach_stiffness_defaults_to_the_nominal_wheelset():
    (curve,) = load_curves([model("p", "polach", POLACH_PARAMS)])
    assert curve.stiffness == polach_stiffness(58.84e3)


def test_a_file_path_loads_in_file_order(tmp_path):
    path = tmp_path / "curves.json"
    path.write_text(json.dumps([TABLE_ENTRY, model("dry", "exponential-peak", PEAK_PARAMS)]))
    for source in (path, str(path)):
        assert [curve.name for curve in load_curves(source)] == ["twin-disc wet", "dry"]


def test_curve_file_error_is_a_parameter_error():
    assert issubclass(CurveFileError, ParameterError)


def test_unreadable_file_is_refused_naming_it(tmp_path):
    missing = tmp_path / "absent.json"
    with pytest.raises(CurveFileError, match="cannot be read") as info:
        load_curves(missing)
    assert str(missing) in str(info.value)


def test_invalid_json_is_refused_naming_the_file_and_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('[\n  {"name": "a",}\n]')
    with pytest.raises(CurveFileError, match="invalid JSON at line 2") as info:
        load_curves(path)
    assert str(path) in str(info.value)


def test_message_names_the_file_the_index_and_the_curve(tmp_path):
    path = tmp_path / "curves.json"
    path.write_text(json.dumps([TABLE_ENTRY, model("wet", "polak", {})]))
    with pytest.raises(CurveFileError) as info:
        load_curves(path)
    assert str(path) in str(info.value) and "curves[1]" in str(info.value) and "'wet'" in str(info.value)


BAD = [
    ({"name": "a"}, ["top level", "non-empty list"]),
    ([], ["top level", "non-empty list"]),
    ([1.5], ["curves[0]", "JSON object"]),
    ([{"creep": [0.01, 0.02], "adhesion": [0.1, 0.2]}], ["curves[0]", "missing 'name'"]),
    ([{"name": 7, "creep": [0.01, 0.02], "adhesion": [0.1, 0.2]}], ["curves[0]", "'name' must be a non-empty string"]),
    ([{"name": "", "creep": [0.01, 0.02], "adhesion": [0.1, 0.2]}], ["'name' must be a non-empty string"]),
    ([TABLE_ENTRY, {**TABLE_ENTRY}], ["curves[1]", "'twin-disc wet'", "duplicate name", "curves[0]"]),
    ([{**TABLE_ENTRY, "model": "polach", "params": POLACH_PARAMS}], ["'twin-disc wet'", "not both"]),
    ([{"name": "a"}], ["'a'", "either measured points", "or a 'model'"]),
    ([{"name": "a", "creep": [0.01, 0.02]}], ["'a'", "missing 'adhesion'"]),
    ([{"name": "a", "model": "polach"}], ["'a'", "missing 'params'"]),
    ([{**TABLE_ENTRY, "source": "lab"}], ["unknown keys ['source']", "valid keys"]),
    ([model("a", "polak", POLACH_PARAMS)], ["'a'", "unknown model 'polak'", "polach, exponential, exponential-peak"]),
    ([model("a", "polach", [0.5])], ["'a'", "'params' must be an object", "mu0"]),
    ([model("a", "polach", {**POLACH_PARAMS, "mu": 0.5})], ["'a'", "unknown 'polach' parameters ['mu']", "mu0"]),
    ([model("a", "exponential", {"static_friction": 0.3})], ["missing 'exponential' parameters", "slope_at_zero"]),
    ([model("a", "exponential-peak", {**PEAK_PARAMS, "peak_adhesion": "0.3"})], ["'peak_adhesion'", "number"]),
    ([model("a", "exponential", {**EXPONENTIAL_PARAMS, "fall_rate": True})], ["'fall_rate'", "number"]),
    ([{**TABLE_ENTRY, "creep": [0.001, "x", 0.01, 0.03, 0.1]}], ["'creep'", "list of numbers"]),
    ([{**TABLE_ENTRY, "adhesion": 0.1}], ["'adhesion'", "list of numbers"]),
    ([{**TABLE_ENTRY, "creep": [0.003, 0.001, 0.01, 0.03, 0.1]}], ["'twin-disc wet'", "strictly increasing"]),
    ([model("a", "polach", {**POLACH_PARAMS, "k_slip": 1.5})], ["curves[0] 'a'", "kS <= kA"]),
    ([model("a", "exponential-peak", {**PEAK_PARAMS, "fall_rate": 0.0})], ["curves[0] 'a'", "peaks"]),
]


@pytest.mark.parametrize("data,words", BAD, ids=[f"bad-{i}" for i in range(len(BAD))])
def test_malformed_curve_data_is_refused_with_a_readable_message(data, words, tmp_path):
    path = tmp_path / "curves.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CurveFileError) as info:
        load_curves(path)
    message = str(info.value)
    assert str(path) in message and all(word in message for word in words), message


def test_constructor_errors_are_wrapped_with_their_cause():
    with pytest.raises(CurveFileError) as info:
        load_curves([model("a", "exponential", {**EXPONENTIAL_PARAMS, "static_friction": -0.3})])
    assert isinstance(info.value.__cause__, ParameterError) and "static_friction" in str(info.value)


def test_round_trip_through_json_gives_equal_curves(tmp_path):
    curves = [condition.curve for condition in RAIL_CONDITIONS.values()]
    curves.append(TabulatedCurve((0.001, 0.003, 0.01, 0.03, 0.1), (0.05, 0.11, 0.16, 0.15, 0.12), "measured"))
    path = tmp_path / "set.json"
    path.write_text(json.dumps([curve_to_json(curve) for curve in curves]))
    assert load_curves(path) == tuple(curves)


def test_curve_without_a_file_form_is_refused():
    class Linear(CreepCurve):
        name = "linear"
        family = 1

        def coefficients(self):
            return None

        def _secant(self, creepage, speed):
            return 100.0 + 0.0 * creepage

        def _slope(self, creepage, speed):
            return 100.0 + 0.0 * creepage

    with pytest.raises(CurveFileError, match="no curve-file form"):
        curve_to_json(Linear())
