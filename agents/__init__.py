"""Decision layer of wheelrail: agents that map the filter bank's residual observation to an adhesion level or
to wheel-slip-protection traction commands.

Every agent shares one interface (:class:`agents.base.Agent`: predict from observations, save, load), so
train.py and evaluate.py treat them alike and a user's own agent plugs in:

===========================  ==========  ============================================================================
kind                         task        what it is
===========================  ==========  ============================================================================
``threshold``                adhesion    the paper's smallest-residual rule, calibrated on training episodes (JSON)
``classifier``               adhesion    torch MLP over 1 s of observations; class and peak-adhesion heads
``ppo``                      adhesion    stable-baselines3 PPO on AdhesionEstimation-v0
``dqn``                      adhesion    stable-baselines3 DQN on AdhesionEstimation-v0
``imm``                      adhesion    Bayes decision on the IMM's model probabilities, calibrated (JSON)
``ppo-wsp``                  traction    stable-baselines3 PPO on TractionControl-v0
``ppo-wsp-braking``          traction    the same PPO on BrakingControl-v0 (wheel-slide protection, agents/braking.py)
``ppo-wsp-seeking``          traction    PPO correcting the seeking rule's command (agents/residual.py)
``ppo-wsp-braking-seeking``  traction    the same, braking
``full-torque``              traction    baseline: no protection
``reactive-wsp``             traction    baseline: conventional cut-and-reapply protection
``seeking-wsp``              traction    baseline: seeks the knee of the measured torque-creepage curve (seeking.py)
``oracle-wsp``               traction    baseline: knows the true creep curve, asks for 0.85 of its peak
``peak-oracle-wsp``          traction    baseline: knows the rail and its true creepage, holds it at the peak (the best)
===========================  ==========  ============================================================================

``stable`` (agents/stability.py) wraps any estimation agent with a rule that holds its class on a steady rail,
or (agents/cautious.py's risk rule) answers the highest class whose stated probability of over-stating the grip
is within a risk; ``guarded`` (agents/guard.py) puts any traction agent under a slip guard, the conventional
protection's cut on a runaway creepage. Neither is in :data:`AGENTS` (nothing to train), but :func:`load_agent`
loads their saved folders.
"""

from __future__ import annotations

from pathlib import Path

from .base import AGENT_FILE, Agent, AgentError, read_record
from .braking import PPOBraking
from .classifier import ClassifierConfig, TorchClassifier
from .guard import GuardedProtection
from .imm import IMMAgent
from .policies import DQNEstimator, PPOEstimator, PPOTraction, SB3Policy
from .residual import PPOSeeking, PPOSeekingBraking
from .seeking import SeekingWSP
from .stability import StableEstimator
from .threshold import ThresholdClassifier
from .wsp import FullTorque, OracleWSP, PeakOracleWSP, ReactiveWSP

#: Agent classes by kind, the names train.py's --agent accepts.
AGENTS: dict[str, type[Agent]] = {cls.kind: cls for cls in (
    ThresholdClassifier, TorchClassifier, PPOEstimator, DQNEstimator, IMMAgent, PPOTraction, PPOBraking, PPOSeeking,
    PPOSeekingBraking, FullTorque, ReactiveWSP, SeekingWSP, OracleWSP, PeakOracleWSP)}


def load_agent(folder: str | Path) -> Agent:
    """The agent saved in ``folder`` (by :meth:`Agent.save` or train.py), whatever its kind. Loading runs no
    code from the folder, and every problem with it is an AgentError naming the file (docs/agents.md,
    "Loading is safe")."""
    return _agent_class(folder).load(folder)


def trust_folder(folder: str | Path) -> Agent:
    """Make loadable a saved agent folder that **you trust**, written by an older wheelrail, and load it: its
    agent.json gains the sha256 of its model files as they are now, and a stable-baselines3 ``model.zip`` is
    converted to ``policy.pt`` (checked to decide exactly as the archive did, then the archive is removed).
    Converting runs stable-baselines3's own loader, which executes any code the archive carries: never call
    this on a folder from someone you do not trust."""
    folder = Path(folder)
    cls = _agent_class(folder)
    cls._trust(folder, read_record(folder))
    return cls.load(folder)


def _agent_class(folder: str | Path) -> type[Agent]:
    kind = read_record(folder)["kind"]
    if kind == StableEstimator.kind:  # a wrapper, not a kind train.py trains (agents/stability.py)
        return StableEstimator
    if kind == GuardedProtection.kind:  # a wrapper too (agents/guard.py)
        return GuardedProtection
    if kind not in AGENTS:
        raise AgentError(f"{Path(folder) / AGENT_FILE} holds an agent of unknown kind {kind!r}; known kinds: "
                         f"{', '.join(AGENTS)}")
    return AGENTS[kind]


__all__ = ["AGENTS", "Agent", "AgentError", "ClassifierConfig", "DQNEstimator", "FullTorque", "GuardedProtection",
           "IMMAgent", "OracleWSP", "PPOBraking", "PPOEstimator", "PPOSeeking", "PPOSeekingBraking", "PPOTraction",
           "PeakOracleWSP", "ReactiveWSP", "SB3Policy", "SeekingWSP", "StableEstimator", "ThresholdClassifier",
           "TorchClassifier", "load_agent", "trust_folder"]
