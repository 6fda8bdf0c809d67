"""agents/seeking.py: the adhesion-seeking protection on the measured torque-creepage tangent."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from agents import load_agent
from agents.base import AgentError
from agents.evaluation import run_traction, traction_metrics
from agents.residual import base_rule
from agents.seeking import SEEK_FLOOR, SeekingWSP, spin_factor
from agents.training import build_baseline
from wheelrail_env.envs.config import ADHESION_REFERENCE, make_config
from wheelrail_env.envs.observation import observation_names
from wheelrail_env.physics.params import MAX_SPEED, MIN_SPEED, PAPER_WHEELSET, REALISTIC_WHEELSET

NAMES = observation_names(make_config(), drive=True)
#: The runaway test on the creepage as measured and the cut alone (stop 26's): the hand-computed cases of the
#: reach and the knee follow one mechanism at a time; the spin factor, the lead and the hold have their own tests.
CUT_ALONE = {"spin_factor": 0.0, "lead": 0.0, "hold_rise": 0.0}


def _rule(names: tuple[str, ...] = NAMES, **settings: float) -> SeekingWSP:
    """SeekingWSP with ``settings``, cutting by the cut alone on the creepage as measured unless they say."""
    return SeekingWSP(names, **{**CUT_ALONE, **settings})


def _observation(adhesion: float, creepage: float, sign: float = 1.0, offset: float = 0.0,
                 speed: float = 25.0) -> np.ndarray:
    """One observation whose drive applies ``adhesion`` (-) at axle creepage ``creepage`` (-) at a measured speed
    ``speed`` (m/s); ``sign`` -1 brakes; ``offset`` is a speed-reference error, added to both wheels' measured
    creepage (-)."""
    observation = np.zeros((1, len(NAMES)), dtype=np.float32)
    observation[0, NAMES.index("speed_ratio")] = speed / MAX_SPEED
    observation[0, NAMES.index("torque_ratio")] = sign * adhesion / ADHESION_REFERENCE
    for name in ("creepage_left_percent", "creepage_right_percent"):
        observation[0, NAMES.index(name)] = 100.0 * (sign * creepage + offset)
    observation[0, NAMES.index("demand_ratio")] = sign * 0.8
    return observation


def _limits(agent: SeekingWSP, points: list[tuple[float, float]], **kwargs: float) -> np.ndarray:
    """The allowed share of the demand after each (adhesion, creepage) decision, from an episode's start."""
    shares = [(float(agent.predict(_observation(a, s, **kwargs), episode_start=i == 0).reshape(-1)[0]) + 1) / 2
              for i, (a, s) in enumerate(points)]
    return np.array(shares)


def test_it_reaches_for_more_while_more_torque_buys_more_force():
    agent = _rule(share=0.35, back=0.9, rate=0.5, pivot=0.1, decision_interval=0.1)
    # tangent 20, then 1 (the knee: a step back), then 20 again: more torque buys more force, so reach by
    # 0.5/s x 0.1 s of what it holds
    limits = _limits(agent, [(0.00, 0.000), (0.02, 0.001), (0.021, 0.002), (0.041, 0.003)])
    np.testing.assert_allclose(limits, [1.0, 1.0, 0.9, 0.9 * 1.05], rtol=1e-6)


def test_it_steps_back_where_the_tangent_collapses():
    agent = _rule(share=0.35, back=0.9, rate=1.0)
    # tangent 20 on the way up, then 2 (a tenth of the rail's own): the knee
    limits = _limits(agent, [(0.00, 0.000), (0.02, 0.001), (0.04, 0.002), (0.042, 0.003)])
    np.testing.assert_allclose(limits[-1], 0.9, rtol=1e-6)


def test_it_steps_back_where_the_creepage_rises_and_the_torque_does_not():
    agent = _rule(back=0.8)
    limits = _limits(agent, [(0.05, 0.002), (0.05, 0.004)])
    np.testing.assert_allclose(limits[-1], 0.8, rtol=1e-6)


def test_the_same_rule_holds_on_a_curve_scaled_in_either_axis():
    """A tangent judged against the rail's own: a curve of half the grip at twice the creepage gives the
    same commands (no slope in the settings)."""
    creepage = np.linspace(0.0, 0.01, 12)
    adhesion = 0.3 * np.tanh(creepage / 0.004)  # a knee near 0.6 %
    first = _limits(_rule(), list(zip(adhesion, creepage)))
    scaled = _limits(_rule(), list(zip(0.5 * adhesion, 2.0 * creepage)))
    np.testing.assert_allclose(first, scaled, rtol=1e-6)
    assert first.min() < 1.0  # the knee was found


def test_a_speed_reference_error_along_the_creepage_drops_out():
    points = [(0.00, 0.000), (0.02, 0.001), (0.04, 0.002), (0.042, 0.003), (0.043, 0.004)]
    np.testing.assert_allclose(_limits(_rule(), points),
                               _limits(_rule(), points, offset=0.004), rtol=1e-5)


def test_a_speed_reference_error_against_the_creepage_drops_out():
    """An offset of -0.4 % folds the first measured creepages through zero; signed differences do not care."""
    points = [(0.00, 0.000), (0.02, 0.001), (0.04, 0.002), (0.042, 0.003), (0.043, 0.004)]
    np.testing.assert_allclose(_limits(_rule(), points),
                               _limits(_rule(), points, offset=-0.004), rtol=1e-5)


def test_it_cuts_a_runaway_and_protects_in_braking_as_in_traction():
    points = [(0.02, 0.002), (0.03, 0.01), (0.031, 0.06)]
    traction = _limits(_rule(runaway=0.05, cut=0.5), points)
    braking = _limits(_rule(runaway=0.05, cut=0.5), points, sign=-1.0)
    np.testing.assert_array_equal(traction, braking)
    assert traction[-1] <= 0.5 * traction[-2] + 1e-6


def test_a_new_batch_size_starts_every_row_afresh():
    agent = _rule()
    _limits(agent, [(0.05, 0.002), (0.05, 0.004)])
    observations = np.concatenate([_observation(0.10, 0.002), _observation(0.10, 0.002)])
    agent.predict(observations)  # two rows: no episode start given, but a new batch
    np.testing.assert_array_equal(agent._reference, [0.0, 0.0])  # no tangent from the origin
    np.testing.assert_array_equal(agent._limit, [1.0, 1.0])


def test_a_setting_too_large_for_a_float_is_refused_on_load(tmp_path):
    folder = _rule().save(tmp_path / "seeking")
    text = (folder / "agent.json").read_text().replace('"memory": 3.0', '"memory": 1' + "0" * 400)
    assert '"memory": 1000' in text
    (folder / "agent.json").write_text(text)
    with pytest.raises(AgentError, match="memory"):
        load_agent(folder)


def test_a_folder_saved_by_the_earlier_rule_is_refused(tmp_path):
    """Stop 24's settings had no pivot; this rule would not command what that one did."""
    folder = _rule().save(tmp_path / "stop-24")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["pivot"]
    (folder / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError, match="pivot"):
        load_agent(folder)


def test_it_forgets_at_an_episode_start():
    agent = _rule(back=0.8)
    _limits(agent, [(0.05, 0.002), (0.05, 0.004)])
    assert (agent.predict(_observation(0.05, 0.006), episode_start=True)[0] + 1) / 2 == 1.0


def test_it_holds_more_of_a_soft_rail_than_the_conventional_rule():
    """On one training rail whose peak lies at 5-7 % creepage (Polach's wet curve, past the conventional
    rule's 3 % cut), under a high demand, the seeker delivers more of what the rail allows."""
    config = make_config(train_conditions=("polach-wet",), demand_mix=(0.0, 0.0, 1.0))
    names = observation_names(config, drive=True)
    reactive = traction_metrics(run_traction(build_baseline("reactive-wsp"), 4, 1_000_000, config), config)
    seeking = traction_metrics(run_traction(SeekingWSP(names), 4, 1_000_000, config), config)
    assert seeking["utilisation"] > reactive["utilisation"] + 0.02


def test_it_round_trips_through_a_folder(tmp_path):
    agent = build_baseline("seeking-wsp", {"decision_interval": 0.05})
    assert agent.decision_interval == 0.05
    agent.save(tmp_path / "seeking")
    loaded = load_agent(tmp_path / "seeking")
    assert type(loaded) is SeekingWSP and loaded.settings() == agent.settings()


def test_after_a_cut_it_reaches_back_in_proportion_to_what_it_holds():
    agent = _rule(runaway=0.05, cut=0.25, rate=2.0, pivot=0.1)
    # a runaway cuts the share to 0.25; then the creepage falls (no tangent) and the rule reaches by 20 %
    limits = _limits(agent, [(0.02, 0.002), (0.03, 0.06), (0.03, 0.01), (0.03, 0.005)])
    np.testing.assert_allclose(limits[1:], [0.25, 0.25 * 1.2, 0.25 * 1.2 ** 2], rtol=1e-6)


def test_below_the_pivot_it_reaches_by_a_fixed_step():
    points = [(0.02, 0.002), (0.03, 0.06), (0.03, 0.01), (0.03, 0.005)]
    # a cut to 0.25, below the pivot 0.5: fixed steps of 2/s x 0.1 s x 0.5 while the share is below it
    limits = _limits(_rule(runaway=0.05, cut=0.25, rate=2.0, pivot=0.5), points)
    np.testing.assert_allclose(limits[1:], [0.25, 0.35, 0.45], rtol=1e-6)
    # a pivot of 1: stop 24's additive reach, 0.2 a decision
    limits = _limits(_rule(runaway=0.05, cut=0.25, rate=2.0, pivot=1.0), points)
    np.testing.assert_allclose(limits[1:], [0.25, 0.45, 0.65], rtol=1e-6)


def test_below_the_reach_speed_it_reaches_in_proportion_to_the_speed():
    points = [(0.02, 0.002), (0.03, 0.06), (0.03, 0.01), (0.03, 0.005)]
    agent = _rule(runaway=0.05, cut=0.25, rate=2.0, pivot=0.5, reach_speed=20.0)
    # at 10 m/s, half the reach: steps of 0.1 x 10 / 20 after a cut to 0.25
    np.testing.assert_allclose(_limits(agent, points, speed=10.0)[1:], [0.25, 0.30, 0.35], rtol=1e-6)
    # at 30 m/s (above the reach speed) the whole reach
    np.testing.assert_allclose(_limits(agent, points, speed=30.0)[1:], [0.25, 0.35, 0.45], rtol=1e-6)
    # below the plant's lowest speed, the reach at that speed
    np.testing.assert_allclose(_limits(agent, points, speed=0.5)[1:],
                               [0.25, 0.25 + 0.1 * MIN_SPEED / 20, 0.25 + 0.2 * MIN_SPEED / 20], rtol=1e-5)


def test_a_reach_speed_of_zero_reaches_alike_at_every_speed():
    points = [(0.02, 0.002), (0.03, 0.06), (0.03, 0.01), (0.03, 0.005)]
    agent = _rule(runaway=0.05, cut=0.25, rate=2.0, pivot=0.5, reach_speed=0.0)
    np.testing.assert_array_equal(_limits(agent, points, speed=3.0), _limits(agent, points, speed=30.0))


def test_from_low_speed_the_speed_reach_slips_less():
    """From 6-8 m/s under a high demand (16 training-condition episodes), where a wheel runs away within a
    decision, the reach in proportion to the speed ends fewer episodes in a slip than the reach alike at every
    speed (5 against 12 when written, cutting by the cut alone)."""
    config = make_config(speed_range=(6.0, 8.0), demand_mix=(0.0, 0.0, 1.0))
    names = observation_names(config, drive=True)
    events = [traction_metrics(run_traction(_rule(names, reach_speed=speed), 16, 1_000_000, config),
                               config)["slip_events"] for speed in (0.0, 20.0)]
    assert events[1] < events[0] - 3


def test_from_low_speed_the_lead_and_the_measured_force_each_slip_less():
    """From 6-8 m/s under a high demand (128 training-condition episodes), the chosen rule ends fewer episodes in
    a slip than the same rule without its lead, or without the rail's measured force, and fewer than half as many
    as with neither (14 against 20, 19 and 34 when written)."""
    config = make_config(speed_range=(6.0, 8.0), demand_mix=(0.0, 0.0, 1.0))
    names = observation_names(config, drive=True)
    variants = {"chosen": {}, "no lead": {"lead": 0.0}, "no spin": {"spin_factor": 0.0, "hold_rise": 0.0},
                "neither": {"lead": 0.0, "spin_factor": 0.0, "hold_rise": 0.0}}
    events = {name: traction_metrics(run_traction(SeekingWSP(names, **settings), 128, 1_000_000, config),
                                     config)["slip_events"] for name, settings in variants.items()}
    assert events["chosen"] < min(events["no lead"], events["no spin"])
    assert 2 * events["chosen"] < events["neither"]


def test_a_folder_saved_without_a_reach_speed_reaches_alike_at_every_speed(tmp_path):
    """Stop 25's rule had no reach_speed: loaded, it commands as it was saved."""
    folder = _rule().save(tmp_path / "stop-25")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["reach_speed"]
    (folder / "agent.json").write_text(json.dumps(record))
    loaded = load_agent(folder)
    assert loaded.settings() == {**record["settings"], "reach_speed": 0.0}
    points = [(0.02, 0.002), (0.03, 0.06), (0.03, 0.01), (0.03, 0.005)]
    np.testing.assert_array_equal(_limits(loaded, points, speed=5.0), _limits(loaded, points, speed=30.0))


def test_a_reach_speed_needs_the_measured_speed():
    names = tuple(n for n in NAMES if n != "speed_ratio")
    with pytest.raises(AgentError, match="speed_ratio"):
        _rule(names, reach_speed=20.0)
    assert _rule(names, reach_speed=0.0).reach_speed == 0.0


def test_the_spin_factor_is_the_wheelsets_spin_inertia_over_its_lever():
    """(I_L + I_R) / (2 N r_o^2): 200 kg m^2 over 2 x 58.84 kN x (0.5 m)^2 for the paper's wheelset; over
    2 x 54.53 kN (the Manchester vehicle's axle load of 11.12 t, halved) x (0.46 m)^2 for the realistic one."""
    assert spin_factor(PAPER_WHEELSET) == pytest.approx(200.0 / (2 * 58.84e3 * 0.25), rel=1e-12)
    axle_load = (1813.0 + 2615.0 / 2 + 32000.0 / 4) * 9.80665
    assert spin_factor(REALISTIC_WHEELSET) == pytest.approx(200.0 / (axle_load * 0.46 ** 2), rel=1e-9)


def test_the_rails_force_is_the_drives_less_what_spun_the_wheelset_up():
    agent = _rule(spin_factor=0.01, decision_interval=0.1)
    # 0.1 of adhesion in use; the creepage rose by 1 % to 5 % at 10 m/s (r_o dω/dt = 10 x 0.01 / 0.1 = 1 m/s^2:
    # 0.01 of adhesion) while the speed rose by 0.05 m/s ((1 + 0.05) x 0.5 m/s^2: 0.00525)
    rail = agent.rail_adhesion(np.array([0.1]), np.array([0.05]), np.array([0.01]), np.array([10.0]),
                               np.array([0.05]))
    np.testing.assert_allclose(rail, [0.1 - 0.01 - 0.00525], rtol=1e-12)


@pytest.mark.parametrize("env_id", ["WheelRail/TractionControl-v0", "WheelRail/BrakingControl-v0"])
def test_the_measured_rail_force_follows_the_plants_creep_force(env_id):
    """From 6-8 m/s under a high demand (training-condition episodes), on decisions past 3 % creepage, the
    rail's force measured from the wheelset's spin over the last two decision intervals is the plant's own creep
    force over them (info's adhesion_used) within 0.002 on average, where the drive's adhesion in use is 0.02
    off (0.0008 against 0.023 in traction, 0.0009 against 0.019 braking, on three episodes when written)."""
    config = make_config(speed_range=(6.0, 8.0), demand_mix=(0.0, 0.0, 1.0))
    names = observation_names(config, drive=True)
    measuring = SeekingWSP(names, spin_factor=spin_factor(config.plant_params))
    env = gym.make(env_id, speed_range=(6.0, 8.0), demand_mix=(0.0, 0.0, 1.0))

    def read(observation: np.ndarray, name: str) -> float:
        return float(observation[names.index(name)])

    def creepage(observation: np.ndarray) -> float:
        return 0.5 * (read(observation, "creepage_left_percent") + read(observation, "creepage_right_percent")) / 100

    drive_error, observer_error = [], []
    for seed in (1_000_003, 1_000_005, 1_000_007):
        agent = SeekingWSP(names)
        observation, _ = env.reset(seed=seed)
        rail_before = None
        for step in range(300):
            before = observation
            observation, _, terminated, truncated, info = env.step(agent.predict(observation,
                                                                                 episode_start=step == 0))
            adhesion, adhesion_before = (read(o, "torque_ratio") * ADHESION_REFERENCE for o in (observation, before))
            if rail_before is not None and abs(creepage(observation)) > 0.03:
                speed, speed_before = (read(o, "speed_ratio") * MAX_SPEED for o in (observation, before))
                rail = measuring.rail_adhesion(np.array([0.5 * (adhesion + adhesion_before)]),
                                               np.array([creepage(observation)]),
                                               np.array([creepage(observation) - creepage(before)]),
                                               np.array([speed]), np.array([speed - speed_before]))[0]
                truth = 0.5 * (info["adhesion_used"] + rail_before)  # the plant's, over the same two intervals
                drive_error.append(abs(adhesion - info["adhesion_used"]))
                observer_error.append(abs(rail - truth))
            rail_before = info["adhesion_used"]
            if terminated or truncated:
                break
    assert len(drive_error) > 100
    assert np.mean(observer_error) < 0.002 and np.mean(drive_error) > 0.01


def test_a_runaway_cut_goes_no_higher_than_back_of_the_rails_measured_force():
    agent = _rule(back=0.9, cut=0.5, runaway=0.05)
    # both run away from a share of 0.8 of a demand of 0.4; the first rail gives 0.04 (0.9 x 0.04 / 0.4 = 0.09,
    # under the cut's 0.4), the second 0.36 (0.81: the cut is lower); no demand: the cut alone
    limit, _ = agent.update(np.full(3, 0.8), np.zeros(3), np.zeros(3), np.full(3, 0.02), np.full(3, 0.06),
                            rail=np.array([0.04, 0.36, 0.04]), demand=np.array([0.4, 0.4, 0.0]))
    np.testing.assert_allclose(limit, [0.09, 0.4, 0.4], rtol=1e-12)


def test_with_a_spin_factor_the_runaway_cut_reads_the_rails_force():
    points = [(0.02, 0.002), (0.03, 0.06)]
    # 25 m/s steady, the creepage rose 5.8 % in 0.1 s: 14.5 m/s^2 x 0.001 s^2/m spun the wheelset up over the two
    # intervals whose adhesion in use averages 0.025, so the rail gave 0.025 - 0.0145 of the demand's 0.4:
    # 0.9 x 0.0105 / 0.4 of the demand, under the cut's 0.25
    observing = _rule(runaway=0.05, cut=0.25, back=0.9, spin_factor=0.001)
    np.testing.assert_allclose(_limits(observing, points)[-1], 0.9 * 0.0105 / 0.4, rtol=1e-5)
    np.testing.assert_allclose(_limits(_rule(runaway=0.05, cut=0.25), points)[-1], 0.25, rtol=1e-6)


def test_a_lead_tests_the_runaway_a_decision_ahead():
    # the creepage rose by 2.8 % to 3 %: under the runaway's 5 % as measured, over it a decision ahead
    points = [(0.02, 0.002), (0.03, 0.03)]
    assert _limits(_rule(runaway=0.05, cut=0.25, lead=0.0), points)[-1] == pytest.approx(1.0)
    assert _limits(_rule(runaway=0.05, cut=0.25, lead=1.0), points)[-1] == pytest.approx(0.25)
    assert _limits(_rule(runaway=0.05, cut=0.25, lead=0.5), points)[-1] == pytest.approx(1.0)
    # a creepage of 8 % falling by 4 % a decision is still a runaway: the lead reads ahead only as it rises
    falling = [(0.02, 0.002), (0.03, 0.12), (0.03, 0.08)]
    np.testing.assert_allclose(_limits(_rule(runaway=0.05, cut=0.5, lead=1.0), falling)[1:], [0.5, 0.25],
                               rtol=1e-6)


def test_a_folder_saved_without_a_spin_factor_or_lead_cuts_by_the_cut_alone(tmp_path):
    """Stop 26's rule had neither: loaded, it commands as it was saved."""
    folder = _rule(cut=0.25, spin_factor=0.001, lead=1.0).save(tmp_path / "stop-26")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["spin_factor"], record["settings"]["lead"], record["settings"]["hold_rise"]
    (folder / "agent.json").write_text(json.dumps(record))
    loaded = load_agent(folder)
    assert loaded.settings() == {**record["settings"], "spin_factor": 0.0, "lead": 0.0, "hold_rise": 0.0}
    points = [(0.02, 0.002), (0.03, 0.06)]
    assert _limits(loaded, points)[-1] == pytest.approx(0.25)


#: A runaway at 25 m/s, then the wheel recovering (creepage falling) while the rail's measured force, with a spin
#: factor of 0.001 s^2/m (the rail = the two intervals' mean adhesion in use - 0.25 x the creepage's rise), rises
#: from 0.0105 to 0.0225 and then falls to 0.01125; a decision whose creepage holds level ends the recovery.
RECOVERY = [(0.02, 0.002), (0.03, 0.06), (0.01, 0.05), (0.01, 0.045)]


def test_while_a_wheel_climbs_back_to_its_peak_the_command_is_held():
    """After the runaway cut to 0.9 x 0.0105 / 0.4 of the demand, the creepage falls 1 % while the rail's force
    rises 0.012: held (with no hold, raised by 2/s x 0.1 s x the pivot's 0.7 of the demand); then the creepage
    falls while the force falls (the rising side, below the peak): raised by the same step."""
    cut = 0.9 * 0.0105 / 0.4
    holding = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(holding, RECOVERY)[1:], [cut, cut, cut + 0.14], rtol=1e-5)
    reaching = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.0, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(reaching, RECOVERY)[1:], [cut, cut + 0.14, cut + 0.28], rtol=1e-5)


def test_the_hold_needs_a_rise_of_the_rails_force_above_its_setting():
    """The same recovery with a hold_rise of 0.02, above the force's rise of 0.012: raised."""
    cut = 0.9 * 0.0105 / 0.4
    agent = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.02, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(agent, RECOVERY)[1:], [cut, cut + 0.14, cut + 0.28], rtol=1e-5)


def test_only_a_wheel_cut_on_a_runaway_and_falling_ever_since_is_held():
    """The creepage held level for a decision after the cut ends the recovery: a later fall with the force
    rising is reached through (as it is without any runaway)."""
    cut = 0.9 * 0.0105 / 0.4
    points = [(0.02, 0.002), (0.03, 0.06), (0.01, 0.05), (0.01, 0.05), (0.01, 0.045)]
    agent = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(agent, points)[1:], [cut, cut, cut + 0.14, cut + 0.28], rtol=1e-5)


def test_the_hold_holds_in_braking_as_in_traction():
    cut = 0.9 * 0.0105 / 0.4
    holding = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(holding, RECOVERY, sign=-1.0)[1:], [cut, cut, cut + 0.14], rtol=1e-5)


def test_a_creepage_that_stops_falling_is_not_held():
    """After a runaway at 7 % the creepage falls 1 % while the rail's force rises (0.008 to 0.0225): held; then it
    holds level at 6 % while the force still rises (to 0.025): the wheel no longer climbs, so raised, by 2/s x
    0.1 s x the pivot's 0.7 of the demand."""
    cut = 0.9 * 0.008 / 0.4
    points = [(0.02, 0.002), (0.03, 0.07), (0.01, 0.06), (0.04, 0.06)]
    agent = _rule(runaway=0.065, cut=0.5, spin_factor=0.001, hold_rise=0.001, pivot=0.7, rate=2.0)
    np.testing.assert_allclose(_limits(agent, points)[1:], [cut, cut, cut + 0.14], rtol=1e-5)


def test_the_hold_needs_a_fall_of_more_than_the_least_rise():
    agent = _rule(spin_factor=0.001, hold_rise=0.001, min_rise=0.0005)
    held = agent.holds(np.array([True, True, False, True]), np.array([-0.0004, -0.0006, -0.0006, -0.0006]),
                       np.array([0.01, 0.01, 0.01, 0.0009]))
    np.testing.assert_array_equal(held, [False, True, False, False])


def test_an_episode_start_ends_a_recovery():
    """A row that restarts in the middle of a recovery starts without one (its state, and its commands, are a
    fresh rule's)."""
    agent = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001)
    fresh = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001)
    _limits(agent, RECOVERY[:2])  # cut on a runaway: recovering
    assert agent._recovering.all()
    restarted = [(float(agent.predict(_observation(a, s), episode_start=i == 0).reshape(-1)[0]) + 1) / 2
                 for i, (a, s) in enumerate(RECOVERY[2:])]
    np.testing.assert_array_equal(restarted, _limits(fresh, RECOVERY[2:]))
    assert not agent._recovering.any()


def test_the_hold_needs_the_rails_measured_force():
    with pytest.raises(AgentError, match="hold_rise"):
        _rule(spin_factor=0.0, hold_rise=0.001)


def test_a_folder_saved_without_a_hold_reaches_again_after_a_cut(tmp_path):
    """Stop 27's rule had no hold_rise: loaded, it commands as it was saved."""
    folder = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.001).save(tmp_path / "stop-27")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["hold_rise"]
    (folder / "agent.json").write_text(json.dumps(record))
    loaded = load_agent(folder)
    assert loaded.settings() == {**record["settings"], "hold_rise": 0.0}
    reaching = _rule(runaway=0.05, cut=0.5, spin_factor=0.001, hold_rise=0.0)
    np.testing.assert_array_equal(_limits(loaded, RECOVERY), _limits(reaching, RECOVERY))


def test_each_vehicle_gets_its_own_spin_factor():
    """The chosen rule reads the rail's force through the spin of the environment's own wheelset: the default
    (the realistic one's, where it was chosen), the paper's on the paper's model, in a baseline and in a residual
    policy's base alike."""
    assert SeekingWSP(NAMES).spin_factor == spin_factor(REALISTIC_WHEELSET)
    assert build_baseline("seeking-wsp").spin_factor == spin_factor(REALISTIC_WHEELSET)
    paper = {"model": "paper"}
    assert build_baseline("seeking-wsp", paper).spin_factor == spin_factor(PAPER_WHEELSET)
    names = observation_names(make_config(**paper), drive=True)
    assert base_rule(names, paper).spin_factor == spin_factor(PAPER_WHEELSET)


def test_a_spin_factor_needs_the_measured_speed():
    names = tuple(n for n in NAMES if n != "speed_ratio")
    with pytest.raises(AgentError, match="speed_ratio"):
        SeekingWSP(names, reach_speed=0.0, spin_factor=0.001)


def test_repeated_cuts_stop_at_the_floor():
    agent = _rule(runaway=0.05, cut=0.25)
    limits = _limits(agent, [(0.03, 0.06 + 0.001 * i) for i in range(6)])
    assert limits[-1] == pytest.approx(SEEK_FLOOR, rel=1e-6)


def test_a_zero_demand_keeps_the_last_direction():
    """Braking, then a decision with no demand: the creepage is still read in the braking direction."""
    braking = [(0.02, 0.002), (0.03, 0.01), (0.031, 0.06)]
    reference = _limits(_rule(runaway=0.05, cut=0.5), braking, sign=-1.0)
    agent = _rule(runaway=0.05, cut=0.5)
    observations = [_observation(a, s, sign=-1.0) for a, s in braking]
    observations[2][0, NAMES.index("demand_ratio")] = 0.0
    shares = [(float(agent.predict(o, episode_start=i == 0).reshape(-1)[0]) + 1) / 2
              for i, o in enumerate(observations)]
    np.testing.assert_allclose(shares, reference, rtol=1e-6)


@pytest.mark.parametrize("settings", [{"share": 1.0}, {"back": 0.0}, {"cut": 1.0}, {"cut": 0.0}, {"pivot": 0.0},
                                      {"pivot": 1.5}, {"rate": 0.0}, {"reach_speed": -1.0},
                                      {"reach_speed": float("inf")}, {"spin_factor": -0.001},
                                      {"spin_factor": 1.0}, {"lead": -0.5}, {"lead": 3.0},
                                      {"spin_factor": 0.001, "hold_rise": -0.001},
                                      {"spin_factor": 0.001, "hold_rise": float("nan")},
                                      {"runaway": float("nan")}, {"memory": -1.0}, {"min_rise": True}])
def test_impossible_settings_are_refused(settings):
    with pytest.raises(AgentError, match="seeking protection"):
        _rule(**settings)


def test_it_needs_the_drive_torque():
    with pytest.raises(AgentError, match="torque_ratio"):
        SeekingWSP(tuple(n for n in NAMES if n != "torque_ratio"))
