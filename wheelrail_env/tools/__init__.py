"""Tools on top of every layer: a scripted simulation (:mod:`.simulate`), the paper's Table 1 and figures
(:mod:`.paper`), episode recording (:mod:`.rollout`), plots (:mod:`.plotting`, matplotlib loaded only when a
plot is drawn) and the command line (:mod:`.cli`, ``python -m wheelrail_env``).
"""

from .simulate import SimulationConfig, SimulationRecord, simulate

__all__ = ["SimulationConfig", "SimulationRecord", "simulate"]
