"""AdhesionEstimation: name the rail's adhesion level from the filter bank's residuals and what the train
measures, every decision interval, along a track whose contamination changes patch by patch."""

from __future__ import annotations

from .tasks import AdhesionTask
from .wheelset_env import WheelsetEnv


class AdhesionEstimationEnv(WheelsetEnv):
    """
    ## Description

    A powered wheelset runs along a track with lateral irregularities whose rail condition changes every few
    hundred metres (dry, wet, leaves, oil, the paper's curves C_A-C_D, ...). Four Kalman-Bucy filters, each
    designed at one point of one creep curve, watch a yaw gyro and a lateral accelerometer; the normalised RMS
    of each filter's residual says which model matches the real wheelset, and so the contact condition
    (Hussain, Mei et al., "Multiple model based real time estimation of wheel-rail contact conditions"). The
    agent reads those residuals, with the measured torque, wheel creepages and speed, and names the adhesion
    class of the rail under the wheels every 0.1 s. The driver's demand and the drive's own cut-and-reapply
    slip protection set the torque; the agent's answer changes nothing in the simulation.

    ## Action Space

    ``Discrete(4)``: the class index, growing with the grip (``thresholds`` (0.05, 0.10, 0.25)):

    | index | class         | meaning (paper, sec. 4)              |
    |-------|---------------|--------------------------------------|
    | 0     | below 0.05    | very low adhesion                    |
    | 1     | 0.05-0.10     | low adhesion                         |
    | 2     | 0.10-0.25     | braking fine, traction limited       |
    | 3     | at least 0.25 | traction and braking fine            |

    With ``action_type="continuous"`` (the ``WheelRail/AdhesionRegression-v0`` id): ``Box(-1, 1, (1,),
    float32)``, the estimated peak adhesion ``0.5 (a + 1) / 2``.

    ## Observation Space

    ``Box(float32)`` of 8 features (4 with ``observation="residuals"``; 4 more, ``previous_class_0..3``, the
    previous answer one-hot, with ``observe_previous_estimate=True``), clipped into its bounds:

    | index | feature                 | bounds          | meaning                                         |
    |-------|-------------------------|-----------------|-------------------------------------------------|
    | 0-3   | residual_1..residual_4  | [0, 10]         | normalised RMS residual of filters 1-4 (-)      |
    | 4     | torque_ratio            | [-1, 1]         | mean applied torque / (2 N r_o 0.5)             |
    | 5     | creepage_left_percent   | [-100, 100]     | 100 (r_o omega_L / v_ref - 1), measured         |
    | 6     | creepage_right_percent  | [-100, 100]     | the same for the right wheel                    |
    | 7     | speed_ratio             | [0, 1]          | speed reference / 100 m/s                       |

    ## Rewards

    Each answer is scored against the truth of the observation it answers: +1 for the right class; otherwise
    minus ``overestimate_penalty`` (2) per class when the estimate has more grip than the rail (the unsafe
    direction) and minus ``underestimate_penalty`` (1) per class when it has less. Continuous actions earn
    ``1 - w |estimate - peak| / 0.05`` with the same weights w (tasks.py). ``change_penalty`` (0 by default,
    needs ``observe_previous_estimate``) is subtracted when the answered class differs from the previous one.

    ## Starting State

    ``reset(seed=...)`` draws the episode (scenario.py): a speed in ``speed_range`` (15-30 m/s), a track class
    from ``tracks`` (FRA 3-5) and its synthesised alignment, a sensor noise factor, a speed-reference error,
    patches of ``patch_length`` (100-400 m) each with a rail condition of the ``split``'s set, and the driver's
    demand. The wheelset starts centred, rolling freely, and coasts for ``warmup_seconds`` (1 s) so that the
    residual windows are full at the first observation.

    ## Episode End

    The episode truncates after ``episode_seconds`` (30 s, 300 decisions), or when a braking train falls
    below ``min_speed``. It never terminates: no answer ends the run. ``step`` before ``reset`` raises
    ``gymnasium.error.ResetNeeded``.

    ## Arguments

    ```python
    import gymnasium as gym
    import wheelrail_env

    env = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=10.0, split="heldout")
    ```

    Every field of :class:`wheelrail_env.envs.config.EnvConfig` is an option (``docs/environments.md`` lists
    them); an unknown option raises a ``TypeError``, a bad value a ``ValueError``, both naming the option.
    ``render_mode="rgb_array"`` draws the residuals, the creep curve with the operating point, and the true
    against the estimated class. ``info`` carries the truth: peak adhesion, class, condition, creepage,
    operating region, raw residuals, and after a step ``estimated_class``.

    ## Version History

    * v0: initial version: the paper's four-filter bank, randomised contamination patches, speed, track
      class, sensor noise and demand.
    """

    task_class = AdhesionTask
