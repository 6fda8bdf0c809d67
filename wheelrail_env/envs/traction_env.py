"""TractionControl (and BrakingControl): wheel-slip protection as a control task, the agent scaling the driver's
demand every decision interval from the filter bank's residuals and what the train measures."""

from __future__ import annotations

from .tasks import TractionTask
from .wheelset_env import WheelsetEnv


class TractionControlEnv(WheelsetEnv):
    """
    ## Description

    A powered wheelset under a driver's traction demand (``mode="braking"``: braking demand, the
    ``WheelRail/BrakingControl-v0`` id) runs along a track whose rail condition changes every few hundred
    metres. The agent is its wheel-slip (wheel-slide) protection: every 0.1 s it sets the share of the demand
    the drive applies, seeing the multiple-model filter bank's residuals (which say how much grip the rail
    has), the wheel creepages measured against the speed reference, the torque, the speed, the demand and its
    own last command. Too much torque for the rail and the wheels slip, wearing wheel and rail and losing
    force; too little and the train is slow.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the multiplier of the demand is ``(a + 1) / 2`` in [0, 1], so a protection
    can only reduce what the driver asks for.

    ## Observation Space

    ``Box(float32)`` of 10 features, clipped into its bounds:

    | index | feature                 | bounds          | meaning                                         |
    |-------|-------------------------|-----------------|-------------------------------------------------|
    | 0-3   | residual_1..residual_4  | [0, 10]         | normalised RMS residual of filters 1-4 (-)      |
    | 4     | torque_ratio            | [-1, 1]         | mean applied torque / (2 N r_o 0.5)             |
    | 5     | creepage_left_percent   | [-100, 100]     | 100 (r_o omega_L / v_ref - 1), measured         |
    | 6     | creepage_right_percent  | [-100, 100]     | the same for the right wheel                    |
    | 7     | speed_ratio             | [0, 1]          | speed reference / 100 m/s                       |
    | 8     | demand_ratio            | [-1, 1]         | the driver's demand as adhesion, over 0.5       |
    | 9     | command                 | [0, 1]          | the multiplier of the demand in force           |

    ## Rewards

    The force delivered in the demanded direction over the most the current rail can deliver (2 N mu_peak,
    so 1 is the best possible), minus ``slip_penalty`` (1) times (|creepage| / peak creepage - 1)+ with the
    traction creepage (both wheels' mean over the interval), minus ``termination_penalty`` (10) on a slip or
    slide event (tasks.py).

    ## Starting State

    As AdhesionEstimation's: ``reset(seed=...)`` draws speed, track class and alignment, sensor noise, speed
    reference error, contamination patches and demand, and the wheelset coasts for ``warmup_seconds`` before
    the first observation.

    ## Episode End

    The episode terminates on a wheel slip or slide event: a wheel's creepage beyond ``slip_limit`` (0.2). It
    truncates after ``episode_seconds`` (30 s) or, braking, below ``min_speed``. ``step`` before ``reset``
    raises ``gymnasium.error.ResetNeeded``.

    ## Arguments

    ```python
    import gymnasium as gym
    import wheelrail_env

    env = gym.make("WheelRail/TractionControl-v0", slip_penalty=2.0)
    env = gym.make("WheelRail/BrakingControl-v0")          # the same task braking: mode="braking"
    ```

    Every field of :class:`wheelrail_env.envs.config.EnvConfig` is an option; an unknown option raises a
    ``TypeError``, a bad value a ``ValueError``. ``render_mode="rgb_array"`` draws the residuals and the creep
    curve with the operating point.

    ## Version History

    * v0: initial version.
    """

    task_class = TractionTask
