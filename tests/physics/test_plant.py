"""Claims of plant.py: conservation, steady state, symmetry, convergence, stability limits, batching,
reproducibility and input checking of the nonlinear wheelset."""

import numpy as np
import pytest

from wheelrail_env.errors import InputShapeError, ParameterError, SpeedRangeError
from wheelrail_env.physics.conditions import creep_curve
from wheelrail_env.physics.creep import creep_forces
from wheelrail_env.physics.params import MIN_SPEED, WheelsetParams
from wheelrail_env.physics.plant import (
    N_STATES,
    OMEGA_L,
    OMEGA_R,
    PSI,
    PSI_DOT,
    STABILITY_LIMIT,
    THETA_S,
    Y_DOT,
    V,
    WheelsetPlant,
    Y,
    integrate,
    max_stable_step,
    state_derivative,
    steady_traction_state,
    stiffest_rate,
)
from wheelrail_env.physics.track import TrackProfile, fra_alignment, sinusoid_profile, step_profile, synthesise

PARAMS = WheelsetParams()
TRACK = synthesise(fra_alignment(4), length=1500.0, seed=3)


def peak_torque(curve_name, params=PARAMS, speed=None):
    return 2.0 * params.normal_load * params.wheel_radius * creep_curve(curve_name).peak_adhesion(speed)


def momentum(state, params=PARAMS):
    """M_v v r_o + I_L omega_L + I_R omega_R: changes only by the applied torque (eqs. 5, 8, 9 summed)."""
    return (params.vehicle_mass * state[..., V] * params.wheel_radius + params.wheel_inertia_left * state[..., OMEGA_L]
            + params.wheel_inertia_right * state[..., OMEGA_R])


def test_generalised_momentum_grows_by_the_torque_impulse():
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    torque = np.linspace(0.0, 0.95, 4000) * peak_torque("C_B")
    before = momentum(plant.state[0]).copy()
    plant.step(torque[:, None], 4000)
    impulse = torque.sum() * plant.time_step
    assert momentum(plant.state[0]) - before == pytest.approx(impulse, rel=1e-10)


def test_steady_traction_state_is_an_equilibrium_but_for_acceleration():
    torque = 0.8 * peak_torque("C_C")
    state = steady_traction_state(PARAMS, "C_C", torque)
    rates = state_derivative(state, PARAMS, "C_C", torque)
    acceleration = torque / PARAMS.wheel_radius / PARAMS.vehicle_mass
    assert rates[V] == pytest.approx(acceleration, rel=1e-12)
    # Wheel spin is in balance to the torque the wheels need to follow the vehicle's acceleration.
    assert abs(rates[OMEGA_L]) < 1e-9 and abs(rates[OMEGA_R]) < 1e-9
    np.testing.assert_array_equal(rates[[Y, PSI, Y_DOT, PSI_DOT, THETA_S]], 0.0)


def test_steady_state_delivers_torque_over_radius():
    torque = 0.6 * peak_torque("C_A")
    plant = WheelsetPlant(PARAMS, "C_A")
    plant.reset(steady_traction_state(PARAMS, "C_A", torque))
    output = plant.step(torque, 2000)
    # The wheels also accelerate with the vehicle: (I_L + I_R) a / r_o^2 of force is kept back.
    inertia_share = (PARAMS.wheel_inertia_left + PARAMS.wheel_inertia_right) / PARAMS.wheel_radius**2
    expected = torque / PARAMS.wheel_radius / (1 + inertia_share / PARAMS.vehicle_mass)
    assert output.tractive_force[-1, 0] == pytest.approx(expected, rel=1e-4)


def test_steady_state_beyond_the_peak_is_refused():
    with pytest.raises(ParameterError, match="peak"):
        steady_traction_state(PARAMS, "C_H", 1.01 * peak_torque("C_H"))


def test_free_rolling_on_straight_track_stays_put():
    plant = WheelsetPlant(PARAMS, "C_A")
    start = plant.state.copy()
    plant.step(0.0, 1000)
    expected = start.copy()
    expected[0, 0] += PARAMS.speed * 1.0  # one second at constant speed
    np.testing.assert_allclose(plant.state, expected, rtol=0, atol=1e-9)


def test_mirrored_track_mirrors_the_lateral_response():
    # Coasting with equal wheel inertias the wheelset is symmetric: y -> -y, psi -> -psi, left <-> right.
    mirrored = TrackProfile(-TRACK.values, TRACK.spacing, TRACK.periodic)
    output = WheelsetPlant(PARAMS, ["C_B", "C_B"], [TRACK, mirrored]).step(0.0, 3000)
    scale = np.abs(output.lateral_position[:, 0]).max()
    np.testing.assert_allclose(output.lateral_position[:, 1], -output.lateral_position[:, 0], atol=1e-12 * scale)
    np.testing.assert_allclose(output.yaw_rate[:, 1], -output.yaw_rate[:, 0],
                               atol=1e-12 * np.abs(output.yaw_rate).max())
    np.testing.assert_allclose(output.omega_left[:, 1], output.omega_right[:, 0], rtol=1e-13)


def test_signals_are_the_state_and_its_derivative():
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    plant.step(1000.0, 500)
    state = plant.state[0].copy()
    output = plant.step(1000.0, 1)
    rates = state_derivative(state, PARAMS, "C_B", 1000.0, float(TRACK.at(state[0])))
    assert output.yaw_rate[0, 0] == state[PSI_DOT]
    assert output.lateral_accel[0, 0] == pytest.approx(rates[Y_DOT], rel=1e-12)
    assert output.speed[0, 0] == state[V]
    assert output.track[0, 0] == pytest.approx(float(TRACK.at(state[0])), rel=1e-12)


def test_rk4_converges_at_fourth_order():
    # A smooth problem: released from a small lateral offset under constant torque on straight track. A
    # piecewise-linear track, a held torque ramp, or a creepage crossing zero (mu(|lambda|) sign(lambda) is
    # not twice differentiable there) would lower the observed order.
    def final_state(time_step):
        plant = WheelsetPlant(PARAMS, "C_B", time_step=time_step)
        start = plant.state[0].copy()
        start[Y] = 0.0005
        plant.reset(start)
        plant.step(0.8 * peak_torque("C_B"), int(round(0.3 / time_step)))
        return plant.state[0]

    reference = final_state(6.25e-5)
    coarse = np.abs(final_state(1e-3) - reference)[[Y, PSI, Y_DOT, PSI_DOT]]
    fine = np.abs(final_state(5e-4) - reference)[[Y, PSI, Y_DOT, PSI_DOT]]
    order = np.log2(coarse / fine)
    assert np.all(order > 3.5), order


def fastest_rate(params, name):
    """Largest |real part| of the eigenvalues of the plant's numerical Jacobian, rolling freely."""
    state = steady_traction_state(params, name, 0.0)
    jacobian = np.empty((N_STATES, N_STATES))
    for j in range(N_STATES):
        delta = np.zeros(N_STATES)
        delta[j] = 1e-7 * max(1.0, abs(state[j]))
        jacobian[:, j] = (state_derivative(state + delta, params, name)
                          - state_derivative(state - delta, params, name)) / (2 * delta[j])
    return np.max(np.abs(np.linalg.eigvals(jacobian).real))


def test_stiffness_bound_covers_the_numerical_jacobian():
    for name in ("C_A", "C_H"):
        fastest = fastest_rate(PARAMS, name)
        bound = stiffest_rate(PARAMS, name, PARAMS.speed)
        assert fastest <= bound
        if name == "C_A":  # where it matters, the bound is tight, not a wild over-estimate
            assert fastest > 0.9 * bound


def _run_without_substeps(plant, torque, n_steps):
    """Integrate with the substep split disabled, to show what it protects against; returns signals."""
    signals = np.empty((plant.batch_size, n_steps, 12))
    torques = np.full((n_steps, plant.batch_size), torque)
    integrate(plant.kernel_arrays()._replace(stiffness=np.zeros(plant.batch_size)), torques, signals)
    return signals.transpose(1, 0, 2)


def test_integration_is_stable_and_accurate_at_the_lowest_speed_on_the_stiffest_curve():
    stiffest = max(("C_A", "polach-dry", "dry"),
                   key=lambda name: creep_curve(name).initial_slope(MIN_SPEED))
    params = PARAMS.replace(speed=MIN_SPEED * 1.01)
    plant = WheelsetPlant(params, stiffest, TRACK)
    assert plant.substeps()[0] > 5
    torque = 0.5 * peak_torque(stiffest, params, MIN_SPEED)
    output = plant.step(torque, 1000)
    assert np.all(np.isfinite(output.signals))
    reference = WheelsetPlant(params, stiffest, TRACK, time_step=1e-4)
    reference.step(torque, 10_000)
    np.testing.assert_allclose(plant.state[0, [Y, PSI, OMEGA_R]], reference.state[0, [Y, PSI, OMEGA_R]],
                               rtol=1e-4, atol=1e-8)


def test_one_step_beyond_the_rk4_limit_goes_wrong():
    # Without the split, steps with |rate dt| > 2.785 are unstable: the creepage runs away until the creep
    # curve's saturation bounds it. The limit is real, not a formality.
    speed = 5.0
    params = PARAMS.replace(speed=speed)
    assert 1e-3 * stiffest_rate(params, "C_A", speed) > 2.785 * 2
    torque = 0.3 * peak_torque("C_A", params)
    unsplit = _run_without_substeps(WheelsetPlant(params, "C_A"), torque, 2000)
    split = WheelsetPlant(params, "C_A").step(torque, 2000).signals
    settled = steady_traction_state(params, "C_A", torque)[OMEGA_R] * params.wheel_radius / speed - 1.0
    creepage = 7  # creepage_right
    # (1.3 % below the steady state: part of the torque accelerates the wheels with the vehicle)
    np.testing.assert_allclose(split[-100:, 0, creepage], settled, rtol=0.02)
    assert np.abs(unsplit[-100:, 0, creepage] - settled).max() > 0.5 * settled


def test_substeps_follow_the_stability_limit():
    plant = WheelsetPlant(PARAMS.replace(speed=10.0), "C_A")
    expected = int(np.ceil(1e-3 / max_stable_step(PARAMS, "C_A", 10.0)))
    assert plant.substeps()[0] == expected == 2
    assert WheelsetPlant(PARAMS.replace(speed=30.0), "C_A").substeps()[0] == 1


def test_speed_below_supported_range_is_refused_at_start():
    plant = WheelsetPlant(PARAMS, "C_A")
    start = plant.state[0].copy()
    start[V] = 0.5 * MIN_SPEED
    with pytest.raises(SpeedRangeError, match="supported range"):
        plant.reset(start)


def test_speed_falling_out_of_range_while_braking_raises():
    light = PARAMS.replace(vehicle_mass=300.0, speed=3.0)
    plant = WheelsetPlant(light, "C_A")
    with pytest.raises(SpeedRangeError, match="reached after"):
        plant.step(-0.5 * peak_torque("C_A", light), 5000)


def test_batch_equals_separate_plants_bit_for_bit():
    conditions = ["C_A", "C_H", "polach-wet"]
    params = [PARAMS, PARAMS.replace(conicity=0.3), PARAMS.replace(speed=30.0)]
    tracks = [TRACK, synthesise(fra_alignment(6), length=1500.0, seed=9), TRACK]
    torque = np.array([5000.0, 1000.0, 3000.0])
    batch = WheelsetPlant(params, conditions, tracks).step(torque, 700)
    for b in range(3):
        single = WheelsetPlant(params[b], conditions[b], tracks[b]).step(torque[b], 700)
        np.testing.assert_array_equal(batch.signals[:, b], single.signals[:, 0])


def test_same_inputs_give_identical_runs_and_seeds_differ():
    def run(seed):
        track = synthesise(fra_alignment(4), length=800.0, seed=seed)
        return WheelsetPlant(PARAMS, "C_C", track).step(2000.0, 500).signals

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_chunked_steps_equal_one_long_step():
    whole = WheelsetPlant(PARAMS, "C_B", TRACK).step(3000.0, 600).signals
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    parts = np.concatenate([plant.step(3000.0, 200).signals for _ in range(3)])
    np.testing.assert_array_equal(whole, parts)


def test_switching_to_low_adhesion_under_high_torque_makes_the_wheel_slip():
    torque = 0.8 * peak_torque("C_A")
    plant = WheelsetPlant(PARAMS, "C_A")
    plant.reset(steady_traction_state(PARAMS, "C_A", torque))
    plant.set_conditions("C_H")
    output = plant.step(torque, 1000)
    assert output.creepage_right[-1, 0] > 10 * creep_curve("C_H").peak_creepage()


@pytest.mark.parametrize("torque,error", [
    (np.nan, InputShapeError), (np.array([1.0, 2.0]), InputShapeError), (np.inf, InputShapeError),
])
def test_bad_torque_is_refused(torque, error):
    plant = WheelsetPlant(PARAMS, "C_A")
    with pytest.raises(error):
        plant.step(torque, 10)
    np.testing.assert_array_equal(plant.state[0, [Y, PSI]], 0.0)  # nothing was integrated


def test_bad_configuration_is_refused():
    with pytest.raises(ParameterError, match="n_steps"):
        WheelsetPlant(PARAMS, "C_A").step(0.0, 0)
    with pytest.raises(ParameterError, match="time_step"):
        WheelsetPlant(PARAMS, "C_A", time_step=0.0)
    with pytest.raises(InputShapeError, match="conditions"):
        WheelsetPlant(PARAMS, ["C_A", "C_B"], batch_size=3)
    with pytest.raises(KeyError, match="valid names"):
        WheelsetPlant(PARAMS, "gravel")
    with pytest.raises(InputShapeError, match="state"):
        WheelsetPlant(PARAMS, "C_A").reset(np.zeros(4))


def test_coned_wheelset_centres_itself_on_a_shifted_track():
    # Conicity makes the wheelset self-centring: after a 5 mm step in the track it settles on the new line.
    track = step_profile(0.005, at_distance=20.0, length=400.0, spacing=0.05)
    plant = WheelsetPlant(PARAMS, "C_A", track)
    output = plant.step(0.0, 6000)
    offset = output.lateral_position[:, 0] - output.track[:, 0]
    assert np.abs(offset[:900]).max() < 1e-12  # nothing happens before the step (at 1 s)
    assert np.abs(offset[1000:]).max() > 1e-3  # the step disturbs the wheelset
    assert abs(offset[-1]) < 1e-6 and abs(output.yaw_angle[-1, 0]) < 1e-7


def test_recorded_creepages_follow_eqs_1_to_3():
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    plant.step(4000.0, 700)
    state = plant.state[0].copy()
    output = plant.step(4000.0, 1)
    v, relative = state[V], state[Y] - float(TRACK.at(state[0]))
    gamma, r_o, l_g = PARAMS.conicity, PARAMS.wheel_radius, PARAMS.half_gauge
    left = (r_o * state[OMEGA_L] - v) / v + l_g * state[PSI_DOT] / v + state[OMEGA_L] * gamma * relative / v
    right = (r_o * state[OMEGA_R] - v) / v - l_g * state[PSI_DOT] / v - state[OMEGA_R] * gamma * relative / v
    assert output.creepage_left[0, 0] == pytest.approx(left, rel=1e-10)
    assert output.creepage_right[0, 0] == pytest.approx(right, rel=1e-10)
    assert output.creepage_lateral[0, 0] == pytest.approx(state[Y_DOT] / v - state[PSI], rel=1e-10)


def test_plant_interpolates_a_non_periodic_track():
    track = sinusoid_profile(0.004, wavelength=7.0, length=200.0, spacing=1.0)
    plant = WheelsetPlant(PARAMS, "C_A", track)
    for _ in range(100):
        distance = plant.state[0, 0]
        output = plant.step(0.0, 1)
        assert output.track[0, 0] == pytest.approx(float(track.at(distance)), rel=1e-12, abs=1e-15)


def test_one_step_is_classical_rk4_of_state_derivative():
    # The track is read at each stage's own position, and the weights are 1/6, 1/3, 1/3, 1/6.
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    plant.step(2000.0, 300)
    start, h = plant.state[0].copy(), plant.time_step

    def rates(state):
        return state_derivative(state, PARAMS, "C_B", 2000.0, float(TRACK.at(state[0])))

    k1 = rates(start)
    k2 = rates(start + 0.5 * h * k1)
    k3 = rates(start + 0.5 * h * k2)
    k4 = rates(start + h * k3)
    plant.step(2000.0, 1)
    np.testing.assert_allclose(plant.state[0], start + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
                               rtol=1e-11, atol=1e-15)


def test_substep_split_equals_the_same_number_of_plain_steps():
    params = PARAMS.replace(speed=5.0)
    coarse = WheelsetPlant(params, "C_A", TRACK)
    n = int(coarse.substeps()[0])
    assert n >= 3
    fine = WheelsetPlant(params, "C_A", TRACK, time_step=1e-3 / n)
    assert fine.substeps()[0] == 1
    torque = 0.3 * peak_torque("C_A", params)
    coarse.step(torque, 300)
    fine.step(torque, 300 * n)
    np.testing.assert_allclose(coarse.state, fine.state, rtol=1e-10, atol=1e-13)


def test_substeps_keep_the_fastest_mode_inside_rk4_real_axis_stability():
    assert STABILITY_LIMIT <= 0.9 * 2.785 + 1e-9  # the documented 10 % margin
    for speed in np.linspace(2.02, 25.0, 24):
        params = PARAMS.replace(speed=float(speed))
        plant = WheelsetPlant(params, "C_A")
        step = plant.time_step / plant.substeps()[0]
        assert fastest_rate(params, "C_A") * step < 2.785, speed


def test_non_finite_state_raises_floating_point_error():
    plant = WheelsetPlant(PARAMS, "C_A")
    plant.state[0, PSI] = np.nan  # bypasses reset's check on purpose: what a blown-up run looks like
    with pytest.raises(FloatingPointError, match="non-finite after 0 steps"):
        plant.step(0.0, 5)


def test_momentum_balance_with_unequal_wheel_inertias():
    params = PARAMS.replace(wheel_inertia_right=250.0)
    plant = WheelsetPlant(params, "C_B", TRACK)
    torque = 0.5 * peak_torque("C_B", params)
    before = momentum(plant.state[0], params).copy()
    plant.step(torque, 2000)
    assert momentum(plant.state[0], params) - before == pytest.approx(torque * 2000 * plant.time_step, rel=1e-10)


def test_recorded_tractive_force_is_the_sum_of_the_wheels_creep_forces():
    plant = WheelsetPlant(PARAMS, "C_B", TRACK)
    plant.step(4000.0, 500)
    output = plant.step(4000.0, 1)
    curve = creep_curve("C_B")
    left, _ = creep_forces(curve, output.creepage_left[0, 0], output.creepage_lateral[0, 0], PARAMS.normal_load)
    right, _ = creep_forces(curve, output.creepage_right[0, 0], output.creepage_lateral[0, 0], PARAMS.normal_load)
    assert output.tractive_force[0, 0] == pytest.approx(float(left + right), rel=1e-12)


def test_restart_of_one_wheelset_leaves_the_others_untouched():
    tracks = [synthesise(fra_alignment(4), length=400.0, seed=s) for s in (1, 2)]
    plant = WheelsetPlant(PARAMS, "C_A", tracks)
    plant.step(3000.0, 200)
    kept = plant.state[0].copy()
    new_track = synthesise(fra_alignment(5), length=900.0, seed=3)
    start = steady_traction_state(PARAMS, "C_C", 1000.0)
    plant.restart(1, start, new_track, "C_C")
    np.testing.assert_array_equal(plant.state[0], kept)
    np.testing.assert_array_equal(plant.state[1], start)
    assert plant.curves[1].name == "C_C" and plant.tracks[1] is new_track
    alone = WheelsetPlant(PARAMS, "C_C", new_track)
    alone.reset(start)
    np.testing.assert_array_equal(plant.step(1000.0, 300).signals[:, 1], alone.step(1000.0, 300).signals[:, 0])


@pytest.mark.parametrize("which, state", [(2, None), (-1, None), (0, np.zeros(3)), (0, "nan"), (0, "slow")])
def test_bad_restart_is_refused(which, state):
    plant = WheelsetPlant(PARAMS, "C_A", batch_size=2)
    good = plant.state[0].copy()
    if state is None:
        state = good
    elif isinstance(state, str):
        kind, state = state, good.copy()
        state[V] = np.nan if kind == "nan" else 0.5
    with pytest.raises((ParameterError, InputShapeError, SpeedRangeError)):
        plant.restart(which, state)


def test_restart_onto_a_longer_or_non_periodic_track_follows_that_track():
    short = synthesise(fra_alignment(4), length=60.0, seed=1)
    plant = WheelsetPlant(PARAMS, "C_A", [short, short])
    for track in (synthesise(fra_alignment(5), length=300.0, seed=4),
                  TrackProfile(values=np.linspace(0.0, 0.01, 501), spacing=0.1, periodic=False, name="ramp")):
        start = steady_traction_state(PARAMS, "C_A", 0.0)
        start[Y] = float(track.values[0])
        plant.restart(1, start, track)
        alone = WheelsetPlant(PARAMS, "C_A", track)
        alone.reset(start)
        np.testing.assert_array_equal(plant.step(0.0, 5000).signals[:, 1], alone.step(0.0, 5000).signals[:, 0])
