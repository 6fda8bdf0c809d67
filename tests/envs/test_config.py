"""Claims of config.py: every option is a field, unknown or invalid options are refused by name, the
train and held-out sets cannot overlap, and the classes follow the paper's thresholds."""

import gymnasium as gym
import numpy as np
import pytest

import wheelrail_env  # registers the ids
import wheelrail_env.errors
from wheelrail_env.envs.config import (
    ADHESION_CLASS_NAMES,
    DEFAULT_HELDOUT_CONDITIONS,
    DEFAULT_TRAIN_CONDITIONS,
    ConfigError,
    EnvConfig,
    adhesion_class,
    make_config,
)
from wheelrail_env.errors import UnknownOptionError, WheelrailError
from wheelrail_env.physics.conditions import creep_curve
from wheelrail_env.physics.creep import ExponentialCurve


def test_defaults_hold_the_papers_held_out_curves_apart():
    from wheelrail_env.physics.curve_generator import TRAINING_DISTRIBUTION

    config = EnvConfig()
    assert set(config.heldout_conditions) == {"C_E", "C_F", "C_G", "C_H"}
    assert not set(DEFAULT_TRAIN_CONDITIONS) & set(DEFAULT_HELDOUT_CONDITIONS)
    assert config.train_conditions is TRAINING_DISTRIBUTION  # issue #17: the generator is the default
    catalogue = EnvConfig(train_conditions=DEFAULT_TRAIN_CONDITIONS)
    assert {curve.name for curve in catalogue.conditions} == set(DEFAULT_TRAIN_CONDITIONS)


def classes_of(names):
    return {int(adhesion_class(creep_curve(name).peak_adhesion(20.0))) for name in names}


def test_every_default_class_has_training_curves_and_the_held_out_set_spans_three():
    """C_E, C_F, C_G, C_H peak at 0.35, 0.25, 0.15, 0.03: no held-out curve lies in [0.05, 0.10)."""
    assert classes_of(DEFAULT_TRAIN_CONDITIONS) == {0, 1, 2, 3}
    assert classes_of(DEFAULT_HELDOUT_CONDITIONS) == {0, 2, 3}


@pytest.mark.parametrize("name, expected", [("C_H", 0), ("C_D", 1), ("C_C", 2), ("C_G", 2), ("C_F", 3), ("C_A", 3)])
def test_papers_curves_fall_in_the_papers_classes(name, expected):
    """Curves built to peak exactly on a threshold (C_D 0.05, C_C 0.10, C_F 0.25) belong to the class above."""
    assert adhesion_class(creep_curve(name).peak_adhesion()) == expected
    assert len(ADHESION_CLASS_NAMES) == 4


def test_make_config_replaces_fields():
    config = make_config(episode_seconds=5.0, tracks=["fra4"])
    assert config.episode_seconds == 5.0 and config.tracks == ("fra4",)


def test_unknown_option_is_named():
    with pytest.raises(ConfigError, match="'episode_length'"):
        make_config(episode_length=3.0)


def test_unknown_option_is_a_type_error_worded_as_pythons():
    """Libraries probe constructors with optional keywords and drop the refused one when the TypeError says
    "unexpected keyword argument 'name'" (TorchRL's GymEnv passes frameskip)."""
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'") as raised:
        make_config(frameskip=1)
    assert isinstance(raised.value, UnknownOptionError) and isinstance(raised.value, WheelrailError)
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make("WheelRail/TractionControl-v0", frameskip=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make_vec("WheelRail/TractionControl-v0", num_envs=2, frameskip=1)


def test_a_bad_value_stays_a_value_error():
    with pytest.raises(ConfigError) as raised:
        make_config(episode_seconds=-1.0)
    assert isinstance(raised.value, ValueError) and not isinstance(raised.value, TypeError)


def test_config_error_is_one_class_wherever_it_is_imported_from():
    assert ConfigError is wheelrail_env.ConfigError is wheelrail_env.errors.ConfigError
    assert UnknownOptionError is wheelrail_env.UnknownOptionError and issubclass(UnknownOptionError, ConfigError)


@pytest.mark.parametrize("option, value", [
    ("episode_seconds", -1.0), ("decision_interval", 0.0105), ("control_interval", 0.03), ("speed_range", (30, 10)),
    ("speed_range", (1.0, 20.0)), ("tracks", ("fra9",)), ("design_track", "fra9"), ("tracks", "fra4"),
    ("noise_range", (1.0,)),
    ("demand_mix", (0.5, 0.5, 0.5)), ("high_demand", (0.2, 0.9)), ("observation", "pixels"), ("mode", "coast"),
    ("split", "test"), ("action_type", "multi"), ("thresholds", (0.2, 0.1)), ("slip_cut", 1.5),
    ("band_limit", 900.0), ("speed_reference_error", float("nan")), ("train_conditions", ("C_A", "snow")),
    ("min_speed", 40.0), ("filter3", "C_Z"), ("time_step", 0.02), ("params", "default"),
    ("episode_seconds", 0.05), ("warmup_seconds", -1.0), ("tracks", ()), ("min_speed", 15.0), ("min_speed", 1.0),
    ("slip_limit", 0.0), ("speed_reference_error", 0.1), ("slip_cut", 1.0), ("window", 1e-4),
    ("highpass_hz", 0.0), ("highpass_hz", 500.0), ("highpass_hz", "0.1"),
    ("change_penalty", -0.5), ("change_penalty", "1"), ("observe_previous_estimate", "yes"),
])
def test_invalid_option_is_refused_by_name(option, value):
    with pytest.raises(ConfigError, match=option):
        make_config(**{option: value})


def test_rule_messages_say_what_is_wrong():
    with pytest.raises(ConfigError, match="whole number of time steps"):
        make_config(decision_interval=0.0105, control_interval=0.0105)
    with pytest.raises(ConfigError, match="valid options"):
        make_config(episode_length=3.0)
    with pytest.raises(ConfigError, match="must be a sequence"):
        make_config(tracks="fra4")


def test_class_boundaries_tolerate_rounding_below_a_threshold():
    assert adhesion_class(np.nextafter(0.10, 0.0)) == 2 and adhesion_class(0.10 - 1e-6) == 1
    assert adhesion_class(np.nextafter(0.25, 0.0)) == 3 and adhesion_class(0.0) == 0


def test_a_curve_in_both_sets_is_refused_even_renamed():
    copy_of_ce = ExponentialCurve.from_peak(0.35, 0.01, 0.5, 10.0, "my curve")
    with pytest.raises(ConfigError, match="disjoint"):
        make_config(train_conditions=("C_A", "C_E"))
    with pytest.raises(ConfigError, match="disjoint"):
        make_config(train_conditions=("C_A", copy_of_ce))


def test_a_filter_designed_on_a_held_out_curve_is_refused():
    with pytest.raises(ConfigError, match="filter3"):
        make_config(filter3="C_H")
    assert make_config(filter3="C_H", heldout_conditions=("C_E",)).filter3 == "C_H"


def test_gymnasium_make_passes_options_and_names_bad_ones():
    env = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=3.0)
    assert env.unwrapped.config.episode_seconds == 3.0
    with pytest.raises(ConfigError, match="'windoww'"):
        gym.make("WheelRail/AdhesionEstimation-v0", windoww=2.0)
    with pytest.raises(ConfigError, match="window"):
        gym.make("WheelRail/TractionControl-v0", window=-1.0)


def test_derived_counts():
    config = EnvConfig(episode_seconds=2.0, decision_interval=0.05, control_interval=0.005)
    assert (config.decision_samples, config.control_samples, config.max_steps, config.n_classes) == (50, 5, 40, 4)
    assert np.isclose(config.decision_interval, config.decision_samples * config.time_step)


@pytest.mark.parametrize("seconds, interval, steps", [(30.0, 0.1, 300), (5.05, 0.1, 51), (0.3, 0.1, 3), (0.1, 0.1, 1),
                                                      (2.0, 0.05, 40), (1.0, 0.3, 4)])
def test_max_steps_counts_the_decisions_until_the_time_limit(seconds, interval, steps):
    """The environment truncates at the first decision whose end reaches episode_seconds (not a rounded ratio)."""
    assert make_config(episode_seconds=seconds, decision_interval=interval).max_steps == steps


@pytest.mark.parametrize("option, value", [
    ("design_params", "nominal"), ("design_params", {"wheelset_mass": 1000.0}), ("drop_fraction", 0.6),
    ("drop_fraction", -0.01), ("drop_fraction", float("nan")), ("drop_fraction", True), ("drop_fraction", "5%"),
])
def test_robustness_options_are_refused_by_name(option, value):
    with pytest.raises(ConfigError, match=option):
        make_config(**{option: value})


def test_the_filters_wheelset_defaults_to_the_plants():
    from wheelrail_env.physics.params import WheelsetParams

    heavy = WheelsetParams(wheelset_mass=1500.0)
    assert make_config(params=heavy).filter_params is heavy
    assert make_config(params=heavy, design_params=WheelsetParams()).filter_params == WheelsetParams()
    assert make_config(drop_fraction=0.5).drop_fraction == 0.5 and EnvConfig().drop_fraction == 0.0


@pytest.mark.parametrize("option, value", [
    ("imm", "yes"), ("imm", 1), ("imm_switch_rate", -0.1), ("imm_switch_rate", float("inf")),
])
def test_imm_options_are_refused_by_name(option, value):
    with pytest.raises(ConfigError, match=option):
        make_config(**{option: value})


def test_the_imms_moving_set_is_never_designed_on_a_held_out_curve():
    with pytest.raises(ConfigError, match="held-out condition C_E"):
        make_config(imm_conditions=("C_A", "C_E"))
    assert make_config(imm_conditions=["C_A", "wet"]).imm_conditions == ("C_A", "wet")  # JSON's list, as a tuple


@pytest.mark.parametrize("option, value", [
    ("imm_conditions", ("C_A",)), ("imm_conditions", ("C_A", "C_A")), ("imm_conditions", ("C_A", "snow")),
    ("imm_conditions", "C_A"), ("design_adhesion_step", 0.0), ("design_adhesion_step", 0.5),
    ("imm_likelihood_scale", 0.0), ("imm_likelihood_scale", 1.5), ("imm_likelihood_scale", True),
])
def test_invalid_imm_and_schedule_options_are_refused_by_name(option, value):
    with pytest.raises(ConfigError, match=option):
        make_config(**{option: value})


def test_a_change_penalty_needs_the_previous_answer_in_the_observation():
    with pytest.raises(ConfigError, match="needs observe_previous_estimate=True"):
        make_config(change_penalty=0.5)
    assert make_config(change_penalty=0.5, observe_previous_estimate=True).change_penalty == 0.5
