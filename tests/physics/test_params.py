"""Claims of params.py: defaults are valid, bad values are refused by name, the array layout is stable."""

import math

import numpy as np
import pytest

from wheelrail_env.errors import ParameterError
from wheelrail_env.physics.params import MAX_SPEED, PARAM_INDEX, WheelsetParams


def test_defaults_are_the_documented_wheelset():
    params = WheelsetParams()
    assert (params.wheelset_mass, params.yaw_inertia, params.half_gauge, params.conicity) == (1250.0, 700.0, 0.7, 0.2)
    assert params.normal_load == pytest.approx(12_000 * 9.80665 / 2, rel=1e-3)  # half a 12 t axle


@pytest.mark.parametrize("field", ["wheelset_mass", "yaw_inertia", "wheel_radius", "normal_load", "speed",
                                   "shaft_stiffness", "conicity"])
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf])
def test_impossible_value_raises_naming_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        WheelsetParams(**{field: value})


def test_non_number_is_refused():
    with pytest.raises(ParameterError, match="wheelset_mass"):
        WheelsetParams(wheelset_mass="heavy")


def test_speed_above_supported_range_is_refused():
    with pytest.raises(ParameterError, match="speed"):
        WheelsetParams(speed=MAX_SPEED + 1.0)


def test_parameter_error_is_a_value_error():
    with pytest.raises(ValueError):
        WheelsetParams(speed=0.0)


def test_replace_validates_and_rejects_unknown_names():
    assert WheelsetParams().replace(speed=30.0).speed == 30.0
    with pytest.raises(ParameterError, match="speed"):
        WheelsetParams().replace(speed=-3.0)
    with pytest.raises(ParameterError, match="valid names"):
        WheelsetParams().replace(sped=30.0)


def test_array_layout_matches_index():
    params = WheelsetParams()
    vector = params.as_array()
    assert vector.dtype == np.float64
    for name, index in PARAM_INDEX.items():
        assert vector[index] == getattr(params, name)


def test_kinematic_wavelength_is_klingel():
    params = WheelsetParams()
    assert params.kinematic_wavelength == pytest.approx(2 * math.pi * math.sqrt(0.5 * 0.7 / 0.2))
