"""agents/braking.py: the stopping test's ideal, distance and extension by hand, the braking baselines on low
adhesion, and the learned wheel-slide protection trained end to end on a tiny budget."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents import load_agent
from agents.braking import (
    BRAKING_SPEED_RANGE,
    START_SPEED,
    STOP_SPEED,
    PPOBraking,
    StoppingError,
    agent_mode,
    ideal_stopping,
    low_adhesion_curves,
    run_stopping,
    stopping_config,
    stopping_distances,
    stopping_extension,
)
from agents.evaluation import TractionRun
from agents.training import build_baseline, train_agent
from wheelrail_env.envs.config import make_config
from wheelrail_env.errors import ConfigError
from wheelrail_env.physics.conditions import creep_curve
from wheelrail_env.physics.curve_generator import HELDOUT_DISTRIBUTION
from wheelrail_env.physics.params import WheelsetParams

MODELS = Path(__file__).resolve().parents[2] / "models"

PAPER = WheelsetParams()  # N = 58.84 kN per wheel, M_v = 60 t
C_H = creep_curve("C_H")  # the held-out curve of peak 0.03, not speed-dependent


def test_the_held_out_set_has_one_low_adhesion_curve():
    assert [c.name for c in low_adhesion_curves(make_config(split="heldout"))] == ["C_H"]


def test_ideal_stopping_at_a_constant_peak_is_v_squared_over_twice_the_deceleration():
    # a = 2 N mu / M_v = 2 x 58,840 x 0.03 / 60,000 = 0.05884 m/s^2; x = (20^2 - 5^2) / (2 a) = 3186.6 m,
    # t = 15 / a = 254.93 s; a ramp rate so fast that the whole demand is there from the first tick
    distance, seconds = ideal_stopping(C_H, PAPER, 20.0, 5.0, demand=0.15, demand_rate=1e9, tick=0.01)
    deceleration = 2 * 58_840.0 * C_H.peak_adhesion() / 60_000.0
    assert deceleration == pytest.approx(0.05884, rel=1e-9)
    assert distance == pytest.approx((20.0**2 - 5.0**2) / (2 * deceleration), rel=1e-9)
    assert seconds == pytest.approx(15.0 / deceleration, rel=1e-9)


def test_ideal_stopping_counts_the_demand_ramp():
    # at 0.25 per second in ticks of 10 ms the demand is 0.0025 (k + 1) at tick k: below the peak 0.03 for the
    # first 11 ticks, then the peak. By hand: those 11 ticks decelerate at 2 N / M_v x 0.0025 (k + 1), then
    # constant deceleration a from the speed they leave.
    per_adhesion = 2 * 58_840.0 / 60_000.0
    v, x = 20.0, 0.0
    for k in range(11):
        end = v - per_adhesion * 0.0025 * (k + 1) * 0.01
        x, v = x + 0.5 * (v + end) * 0.01, end
    a = per_adhesion * 0.03
    expected = x + (v**2 - 25.0) / (2 * a)
    distance, _ = ideal_stopping(C_H, PAPER, 20.0, 5.0, demand=0.15, demand_rate=0.25, tick=0.01)
    assert distance == pytest.approx(expected, rel=1e-12)
    assert distance - (400.0 - 25.0) / (2 * a) == pytest.approx(1.1, abs=0.05)  # the ramp costs about 1.1 m


def test_ideal_stopping_is_limited_by_a_demand_below_the_peak():
    distance, _ = ideal_stopping(C_H, PAPER, 20.0, 5.0, demand=0.01, demand_rate=1e9, tick=0.01)
    assert distance == pytest.approx(375.0 / (2 * 2 * 58_840.0 * 0.01 / 60_000.0), rel=1e-9)


def _run(speeds: list[list[float]], slipped: list[bool], dt: float = 0.1) -> TractionRun:
    width = max(len(s) for s in speeds)
    speed = np.zeros((len(speeds), width))
    alive = np.zeros(speed.shape, dtype=bool)
    for e, row in enumerate(speeds):
        speed[e, :len(row)], alive[e, :len(row)] = row, True
    zeros = np.zeros(speed.shape)
    return TractionRun(alive=alive, delivered=zeros, possible=zeros, beyond_peak=alive & False, creepage=zeros,
                       speed=speed, peak_adhesion=zeros, multiplier=zeros, slip_event=np.array(slipped),
                       condition=np.full(speed.shape, "C_H", dtype=object), decision_interval=dt)


def test_stopping_distance_integrates_the_speed_to_the_crossing():
    # from 20 m/s, interval ends 15, 10, 4 m/s (0.1 s each), stopped at 5 m/s:
    # 0.1 (20 + 15) / 2 + 0.1 (15 + 10) / 2 + (10 - 5) / (10 - 4) x 0.1 (10 + 5) / 2 = 1.75 + 1.25 + 0.625
    distance, stopped = stopping_distances(_run([[15.0, 10.0, 4.0]], [False]), 20.0, 5.0)
    assert distance[0] == pytest.approx(3.625, rel=1e-12) and stopped[0]


def test_a_run_ended_by_a_slide_has_not_stopped():
    # the same speeds, but the episode ended on a slide: its distance is what it ran, and it did not stop
    distance, stopped = stopping_distances(_run([[15.0, 10.0, 4.0], [19.0]], [True, False]), 20.0, 5.0)
    assert not stopped.any()
    assert distance == pytest.approx([1.75 + 1.25 + 0.1 * (10 + 4) / 2, 0.1 * (20 + 19) / 2], rel=1e-12)


def test_stopping_extension_by_hand():
    np.testing.assert_allclose(stopping_extension([3300.0, 3000.0, 2850.0], 3000.0), [0.10, 0.0, -0.05])


def test_stopping_config_brakes_on_the_one_curve_at_a_constant_demand():
    config = stopping_config(C_H, make_config(model="paper"), speed=8.0, stop_speed=5.0, demand=0.15)
    assert config.mode == "braking" and [c.name for c in config.conditions] == ["C_H"]
    assert config.speed_range == (8.0, 8.0) and config.min_speed == 5.0 and config.demand_mix == (0.0, 0.0, 1.0)
    _, seconds = ideal_stopping(C_H, PAPER, 8.0, 5.0, 0.15, config.demand_rate, config.control_interval)
    assert config.episode_seconds == pytest.approx(np.ceil(3.0 * seconds))  # three times the ideal's time


def test_stopping_config_refuses_a_training_curve():
    with pytest.raises(ConfigError, match="C_D"):
        stopping_config(creep_curve("C_D"), speed=8.0)


def test_a_validation_stopping_test_runs_on_one_training_rail():
    config = stopping_config(creep_curve("C_D"), make_config(model="paper"), speed=8.0, split="train")
    assert config.split == "train" and [c.name for c in config.conditions] == ["C_D"]


def test_a_validation_stopping_test_refuses_a_held_out_rail():
    with pytest.raises(ConfigError, match="C_H"):
        stopping_config(C_H, make_config(model="paper"), speed=8.0, split="train")


def test_a_validation_stopping_test_refuses_a_held_out_region_rail():
    curve = HELDOUT_DISTRIBUTION.sample(1, 0)[0]
    with pytest.raises(StoppingError, match="held-out region"):
        stopping_config(curve, make_config(model="paper"), speed=8.0, split="train")


def test_a_stopping_test_on_another_split_is_refused():
    with pytest.raises(StoppingError, match="validation"):
        stopping_config(C_H, speed=8.0, split="validation")


@pytest.fixture(scope="module")
def stopping():
    """The stopping test on C_H from 8 m/s (about 51 s of ideal braking), 4 runs each, fixed seeds."""
    base = make_config(model="paper", split="heldout")
    return {kind: run_stopping(build_baseline(kind, {"model": "paper"}), (C_H,), 4, 2_000_000, base, speed=8.0)
            for kind in ("full-torque", "reactive-wsp", "peak-oracle-wsp")}


def test_reactive_wsp_slides_less_than_no_protection_on_low_adhesion(stopping):
    assert stopping["full-torque"]["slide_events"] == 4  # the whole 0.15 brake on a 0.03 rail: every run slides
    assert stopping["reactive-wsp"]["slide_events"] == 0 and stopping["reactive-wsp"]["stopped_share"] == 1.0


def test_the_peak_oracle_stops_shorter_than_the_reactive_rule(stopping):
    assert stopping["peak-oracle-wsp"]["stopped_share"] == 1.0
    assert (stopping["peak-oracle-wsp"]["stopping_distance_extension"]
            < stopping["reactive-wsp"]["stopping_distance_extension"])


def test_a_run_that_never_stops_has_no_extension(stopping):
    assert stopping["full-torque"]["stopping_distance_extension"] is None
    assert stopping["full-torque"]["curves"]["C_H"]["stopped_share"] == 0.0


def test_the_learned_braking_protection_trains_end_to_end(tmp_path):
    metrics = train_agent("ppo-wsp-braking", tmp_path / "run", timesteps=64,
                          env_options={"episode_seconds": 1.0, "model": "paper"})
    assert metrics["kind"] == "ppo-wsp-braking" and "utilisation" in metrics["validation"]
    record = json.loads((tmp_path / "run" / "train_config.json").read_text())
    assert record["policy"]["env_options"]["mode"] == "braking"
    agent = load_agent(tmp_path / "run")
    assert isinstance(agent, PPOBraking) and agent_mode(agent) == "braking"
    actions = agent.predict(np.zeros((3, agent.n_features), dtype=np.float32), episode_start=np.ones(3, bool))
    assert actions.shape == (3, 1) and np.all(np.abs(actions) <= 1.0)


def test_rules_have_no_mode_and_ppo_wsp_is_traction():
    assert agent_mode(build_baseline("reactive-wsp")) is None
    assert PPOBraking.defaults.env_options["mode"] == "braking"


def test_the_braking_agent_trains_at_every_speed_a_stop_passes_through():
    # a 30 s episode from the environment's 15-30 m/s never brakes a low-adhesion rail below about 12 m/s; the
    # stopping test brakes from START_SPEED to STOP_SPEED, so training must start as low as just above the stop
    import gymnasium as gym

    config = make_config(**PPOBraking.defaults.env_options)
    low, high = config.speed_range
    assert STOP_SPEED < low <= STOP_SPEED + 1.5 and high >= START_SPEED
    env = gym.make("WheelRail/BrakingControl-v0", **{**PPOBraking.defaults.env_options, "episode_seconds": 1.0})
    speeds = [env.reset(seed=seed)[1]["speed"] for seed in range(40)]
    env.close()
    assert min(speeds) < 10.0 < max(speeds)


def test_the_shipped_braking_agent_carries_its_training_speeds_and_its_held_out_figures_use_the_environment_s(
        monkeypatch):
    import agents.shipped as shipped

    agent = load_agent(MODELS / "ppo-wsp-braking")
    assert agent.env_options["speed_range"] == list(BRAKING_SPEED_RANGE)
    assert make_config(**agent.env_options).speed_range == BRAKING_SPEED_RANGE
    # the shipped-figures record runs the protection in its mode on the environment's own speeds, as evaluate.py
    seen = {}
    original = shipped.run_traction

    def spy(agent, episodes, seed, config):
        seen.update(speed_range=config.speed_range, mode=config.mode)
        return original(agent, episodes, seed, config)

    monkeypatch.setattr(shipped, "run_traction", spy)
    shipped.heldout_figures({"ppo-wsp-braking": agent}, {**shipped.settings(None), "episodes": 2})
    assert seen == {"speed_range": make_config().speed_range, "mode": "braking"}
