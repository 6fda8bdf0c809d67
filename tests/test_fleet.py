"""Claims of fleet.py: wheelsets of a fleet are independent (a fleet of N is N fleets of one, bit for bit),
the warm-up fills the windows, patches change the rail from the next interval, the drive's slip protection
holds a slipping wheel, the bank follows the speed, and the truth labels mean what they say."""

import dataclasses

import numpy as np
import pytest

from wheelrail_env.config import EnvConfig
from wheelrail_env.creep import creep_curve
from wheelrail_env.fleet import WheelsetFleet, curve_peak
from wheelrail_env.scenario import draw_scenario

CONFIG = EnvConfig(episode_seconds=3.0)


def scripted(config, seed=0, demand=None, curves=None, starts=None, speed=None, speed_error=None):
    """A drawn scenario with some of its parts replaced."""
    scenario = draw_scenario(config, np.random.default_rng(seed))
    changes = {}
    if demand is not None:
        changes["demand"] = np.full_like(scenario.demand, demand)
    if curves is not None:
        changes["patch_curves"] = tuple(creep_curve(c) for c in curves)
        changes["patch_starts"] = np.array(starts, dtype=float)
    if speed is not None:
        changes["speed"] = speed
    if speed_error is not None:
        changes["speed_reference_error"] = speed_error
    return dataclasses.replace(scenario, **changes)


def snapshot(summary):
    return {f.name: np.copy(getattr(summary, f.name)) for f in dataclasses.fields(summary)}


def test_a_fleet_of_n_is_n_fleets_of_one():
    fleet = WheelsetFleet(CONFIG, 3)
    singles = [WheelsetFleet(CONFIG, 1) for _ in range(3)]
    for b in range(3):
        fleet.start(b, np.random.default_rng(b))
        singles[b].start(0, np.random.default_rng(b))
    for _ in range(15):
        together = snapshot(fleet.advance())
        for b, single in enumerate(singles):
            alone = snapshot(single.advance())
            for name, value in together.items():
                np.testing.assert_array_equal(value[b], alone[name][0], err_msg=name)


def test_the_same_generator_gives_the_same_run_bit_for_bit():
    runs = []
    for _ in range(2):
        fleet = WheelsetFleet(CONFIG, 1)
        fleet.start(0, np.random.default_rng(9))
        runs.append([snapshot(fleet.advance()) for _ in range(10)])
    for first, second in zip(*runs):
        for name in first:
            np.testing.assert_array_equal(first[name], second[name])


def test_warm_up_fills_the_windows_before_the_first_observation():
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(1))
    assert fleet.last.time[0] == 0.0 and fleet.last.steps[0] == 0
    assert np.all(fleet.last.residuals[0] > 0.0)
    assert fleet.last.torque[0] == 0.0  # the warm-up coasts
    cold = WheelsetFleet(dataclasses.replace(CONFIG, warmup_seconds=0.0), 1)
    cold.start(0, np.random.default_rng(1))
    assert np.all(cold.last.residuals[0] == 0.0)


def test_a_new_patch_changes_the_rail_from_the_next_interval():
    scenario = scripted(CONFIG, curves=("C_A", "leaves"), starts=(0.0, 25.0), speed=20.0, demand=0.0)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)  # 20 m of warm-up: 5 m to go
    names, on_patch = [], []
    for _ in range(6):
        fleet.advance()
        names.append(fleet.last.condition[0])
        on_patch.append(fleet.last.seconds_on_patch[0])
    first_leaves = names.index("leaves")
    assert names[:first_leaves] == ["C_A"] * first_leaves and set(names[first_leaves:]) == {"leaves"}
    assert 2 <= first_leaves <= 4  # 5 m at 20 m/s: 0.25 s, the interval after the crossing
    assert on_patch[first_leaves] == pytest.approx(0.1)
    assert fleet.last.peak_adhesion[0] == pytest.approx(0.04)


def test_slip_protection_holds_a_wheel_on_leaves_under_a_high_demand():
    scenario = scripted(CONFIG, curves=("leaves",), starts=(0.0,), demand=0.3)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    worst = max(fleet.advance().max_creepage[0] for _ in range(20))
    assert fleet.last.multiplier[0] < 0.5
    assert worst < 0.1
    unprotected = WheelsetFleet(CONFIG, 1)
    unprotected.start(0, np.random.default_rng(0), scenario)
    runaway = max(unprotected.advance(np.ones(1)).max_creepage[0] for _ in range(20))
    assert runaway > 0.2


def test_the_bank_is_redesigned_when_the_speed_leaves_its_cell():
    scenario = scripted(CONFIG, curves=("C_A",), starts=(0.0,), speed=20.0, demand=0.3)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    assert fleet.last.design_speed[0] == 20.0
    speeds, designs = [], []
    for _ in range(30):  # 0.3 of adhesion accelerates the 60 t at ~0.6 m/s^2
        fleet.advance()
        speeds.append(fleet.last.measured_speed[0])
        designs.append(fleet.last.design_speed[0])
    assert designs[-1] > 20.0
    assert all(abs(s - d) <= 0.75 * CONFIG.design_speed_step + 0.1 for s, d in zip(speeds, designs))


def test_coasting_is_linear_and_measured_creepage_shows_the_speed_reference_error():
    scenario = scripted(CONFIG, curves=("C_B",), starts=(0.0,), demand=0.0, speed_error=0.004)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    summary = fleet.advance()
    assert summary.region[0] == 0 and summary.adhesion_class[0] == 2 and summary.condition[0] == "C_B"
    assert abs(summary.creepage[0]) < 1e-5
    np.testing.assert_allclose(summary.measured_creepage[0], 1.0 / 1.004 - 1.0, atol=2e-4)


def test_regions_follow_utilisation_and_the_peak():
    """Moderate demand on dry rail is linear; 0.3 of demand on C_C (peak 0.1) drives past the peak."""
    fleet = WheelsetFleet(CONFIG, 2)
    fleet.start(0, np.random.default_rng(0), scripted(CONFIG, curves=("C_A",), starts=(0.0,), demand=0.05))
    fleet.start(1, np.random.default_rng(0), scripted(CONFIG, curves=("C_C",), starts=(0.0,), demand=0.3))
    regions = np.array([fleet.advance().region.copy() for _ in range(20)])
    assert np.all(regions[5:, 0] == 0)
    assert np.any(regions[:, 1] == 2)
    peak_creepage, _ = curve_peak(creep_curve("C_C"), 20.0)
    assert fleet.last.peak_creepage[1] == pytest.approx(peak_creepage)


def test_truth_uses_the_speed_dependent_peak_of_polachs_curves():
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scripted(CONFIG, curves=("polach-dry",), starts=(0.0,), demand=0.0,
                                                      speed=16.0))
    fleet.advance()
    expected = creep_curve("polach-dry").peak_adhesion(16.0)
    assert fleet.last.peak_adhesion[0] == pytest.approx(expected, rel=2e-3)
    assert fleet.last.peak_adhesion[0] != pytest.approx(creep_curve("polach-dry").peak_adhesion(30.0), rel=2e-3)


def test_without_noise_the_run_is_deterministic_and_the_noise_factor_scales_it():
    quiet = scripted(CONFIG, curves=("C_B",), starts=(0.0,), demand=0.1)
    quiet = dataclasses.replace(quiet, noise_factor=0.0, speed_reference_error=0.0)
    loud = dataclasses.replace(quiet, noise_factor=2.0)
    results = []
    for scenario, seed in ((quiet, 1), (quiet, 2), (loud, 1)):
        fleet = WheelsetFleet(CONFIG, 1)
        fleet.start(0, np.random.default_rng(seed), scenario)
        for _ in range(5):
            fleet.advance()
        results.append(snapshot(fleet.last))
    for name in ("residuals", "measured_creepage", "measured_speed"):
        np.testing.assert_array_equal(results[0][name], results[1][name], err_msg=name)  # no noise: seed is moot
        assert not np.array_equal(results[0][name], results[2][name]), name
    np.testing.assert_allclose(results[0]["measured_speed"], results[0]["speed"], rtol=1e-3)


def test_start_designs_the_bank_for_the_episodes_track_and_speed():
    from wheelrail_env.fleet import bank_designs

    fleet = WheelsetFleet(CONFIG, 2)
    for b, (track, speed) in enumerate((("fra5", 27.3), ("fra3", 16.6))):
        scenario = dataclasses.replace(scripted(CONFIG, speed=speed, demand=0.0), track_name=track)
        fleet.start(b, np.random.default_rng(b), scenario)
        assert fleet.bank.filters[b] == bank_designs(CONFIG.params, CONFIG.sensors, track, round(speed),
                                                     CONFIG.filter3, CONFIG.time_step)


def test_the_bank_is_not_redesigned_within_its_cell():
    scenario = scripted(CONFIG, curves=("C_A",), starts=(0.0,), speed=20.0, demand=0.3)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    design, measured = fleet.last.design_speed[0], fleet.last.measured_speed[0]
    changes = 0
    for _ in range(30):  # a summary reports the bank that filtered its interval: a redesign shows one later
        fleet.advance()
        changed = fleet.last.design_speed[0] != design
        assert changed == (abs(measured - design) > 0.75 * CONFIG.design_speed_step)
        design, measured = fleet.last.design_speed[0], fleet.last.measured_speed[0]
        changes += changed
    assert changes >= 1


def test_a_patch_reached_during_the_warm_up_rules_the_first_interval():
    scenario = scripted(CONFIG, curves=("C_A", "oil"), starts=(0.0, 10.0), speed=20.0, demand=0.0)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    assert fleet.last.condition[0] == "C_A"  # the warm-up ran (mostly) on C_A
    fleet.advance()
    assert fleet.last.condition[0] == "oil" and fleet.last.peak_adhesion[0] == pytest.approx(0.07)


def test_the_warm_up_runs_its_whole_length_and_intervals_count_time():
    scenario = scripted(CONFIG, curves=("C_A",), starts=(0.0,), speed=20.0, demand=0.0)
    fleet = WheelsetFleet(CONFIG, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    assert fleet.plant.state[0, 0] == pytest.approx(20.0 * CONFIG.warmup_seconds, rel=1e-6)
    assert fleet.advance(intervals=3).time[0] == pytest.approx(0.3) and fleet.last.steps[0] == 3


def test_without_warm_up_the_first_summary_is_the_rolling_start():
    config = dataclasses.replace(CONFIG, warmup_seconds=0.0)
    scenario = scripted(config, curves=("C_A",), starts=(0.0,), speed=20.0, speed_error=0.003, demand=0.05)
    fleet = WheelsetFleet(config, 1)
    fleet.start(0, np.random.default_rng(0), scenario)
    assert fleet.last.measured_speed[0] == pytest.approx(20.0 * 1.003)
    fleet.advance()
    full = 2 * config.params.normal_load * config.params.wheel_radius * scenario.demand[:10].mean()
    assert fleet.last.torque[0] == pytest.approx(full)  # the protection starts at the full demand


def test_braking_past_the_peak_is_the_slip_region_and_the_multiplier_stays_at_most_one():
    config = dataclasses.replace(CONFIG, mode="braking")
    fleet = WheelsetFleet(config, 1)
    fleet.start(0, np.random.default_rng(0), scripted(config, curves=("C_C",), starts=(0.0,), demand=-0.3))
    regions, multipliers = [], []
    for _ in range(20):
        fleet.advance()
        regions.append(fleet.last.region[0])
        multipliers.append(fleet.last.multiplier[0])
    assert 2 in regions and fleet.last.adhesion_used[0] < 0.0
    assert max(multipliers) <= 1.0 and min(multipliers) < 1.0


def test_regions_are_the_documented_rule_at_every_decision():
    fleet = WheelsetFleet(CONFIG, 8)
    for b in range(8):
        fleet.start(b, np.random.default_rng(40 + b))
    seen, near_threshold = set(), 0
    for _ in range(60):
        s = fleet.advance()
        utilisation = np.abs(s.adhesion_used) / s.peak_adhesion
        expected = np.where(np.abs(s.creepage) > s.peak_creepage, 2, np.where(utilisation >= 0.5, 1, 0))
        np.testing.assert_array_equal(s.region, expected)
        seen |= set(s.region.tolist())
        near_threshold += int(np.sum((utilisation >= 0.5) & (utilisation < 0.6) & (s.region == 1)))
    assert seen == {0, 1, 2} and near_threshold > 0
