"""A slip guard: the conventional protection kept as the outer envelope of any traction agent.

A learned wheel-slip protection optimises the adhesion it delivers; nothing in its training stops one of its
seeds from learning to ride close enough to the peak that, on a rail it has not met, the wheel runs away
(issue #17: two of five ppo-wsp seeds slipped in 20 and 27 of 256 held-out traction episodes, the
conventional protection in 6). Railway practice keeps a fixed last line of defence below any adhesion
optimiser: a drive's slip detector (and, braking, the wheel-slide protection of EN 15595) acts on the measured
wheel speed whatever the controller above it asks for.

:class:`GuardedProtection` wraps any traction agent (a learned policy, a baseline) with a :class:`SlipGuard`:
every decision it applies the lower of the inner agent's command and the guard's limit, a cut-and-reapply rule
(:func:`agents.wsp.cut_and_reapply`, ReactiveWSP's) on the measured wheel creepage, the larger of the two
wheels' (the observation's ``creepage_*_percent`` against the speed reference; a slip event is either wheel
past the slip limit). Above
``threshold`` the limit becomes ``cut`` times the command applied at the previous decision (not times the
limit: under an inner agent asking for less than the limit, a cut of the limit alone would not reduce what
the wheel gets); below it the limit recovers by ``recovery`` per second up to 1. Below the threshold the
guard never cuts, so it costs little where the inner agent keeps the wheel below the threshold;
:data:`SLIP_GUARD`'s threshold is chosen on validation episodes (below).

It reads magnitudes only, so it guards braking (BrakingControl) as traction. Saved as a folder whose
agent.json (kind ``"guarded"``) holds the guard, with the wrapped agent saved whole in its ``inner``
sub-folder, loaded with every check of :func:`agents.load_agent`; nothing but JSON and the inner agent's
checked files is read. The guard's setting is chosen on training-condition validation episodes
(benchmarks/slip_guard.py), never on a held-out curve.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .base import INNER_FOLDER, Agent, AgentError, Wrapper, as_batch, episode_mask, finite_number
from .wsp import cut_and_reapply

#: Thresholds benchmarks/slip_guard.py chooses among, measured wheel creepage, -: from the conventional
#: protection's 3 % (EnvConfig.slip_threshold) up past the training distribution's largest peak creepage (8 %).
GUARD_THRESHOLDS = (0.03, 0.04, 0.05, 0.06, 0.08, 0.12)


@dataclass(frozen=True)
class SlipGuard:
    """The guard's cut-and-reapply limit on the measured wheel creepage (agents/wsp.py's ReactiveWSP's rule,
    its cut anchored to the applied command)."""

    threshold: float
    """Measured wheel creepage above which the command is cut, - (0.1 = 10 %)."""
    cut: float = 0.5
    """Factor on the previous decision's applied command at each decision above the threshold, -."""
    recovery: float = 0.5
    """Rise of the limit per second below the threshold, 1/s."""
    decision_interval: float = 0.1
    """Time between decisions, s (the environment's EnvConfig.decision_interval)."""

    def __post_init__(self) -> None:
        for name in ("threshold", "cut", "recovery", "decision_interval"):
            value = getattr(self, name)
            if not finite_number(value):
                raise AgentError(f"a slip guard's {name} must be a finite number, got {value!r}")
        if not (self.threshold > 0 and 0 <= self.cut < 1 and self.recovery > 0 and self.decision_interval > 0):
            raise AgentError("a slip guard needs threshold > 0, 0 <= cut < 1, recovery > 0 and decision_interval > "
                             f"0; got {asdict(self)}")

    def to_json(self) -> dict[str, float]:
        return {key: float(value) for key, value in asdict(self).items()}

    @classmethod
    def from_json(cls, spec: Any) -> "SlipGuard":
        """The guard a :meth:`to_json` dict describes; AgentError on anything else."""
        fields = ("threshold", "cut", "recovery", "decision_interval")
        if not isinstance(spec, dict) or set(spec) != set(fields):
            raise AgentError(f"a slip guard is a JSON object with exactly the keys {', '.join(fields)}; got {spec!r}")
        return cls(**spec)



def wheel_creepage(observations: np.ndarray, feature_names: tuple[str, ...]) -> np.ndarray:
    """The larger of the two wheels' measured longitudinal creepage magnitudes, - (B,), from observations (B, F)
    holding ``creepage_left_percent`` and ``creepage_right_percent`` (percent of the speed reference)."""
    left = observations[:, feature_names.index("creepage_left_percent")]
    right = observations[:, feature_names.index("creepage_right_percent")]
    return np.maximum(np.abs(left), np.abs(right)) / 100.0


#: The guard evaluate.py puts below every learned protection (NAME+guard), chosen by
#: ``benchmarks/slip_guard.py --runs runs/sweep-wsp runs/sweep-brake`` on each training seed's own validation
#: block (training conditions, 256 episodes; never a held-out curve): one guard for traction and braking, the
#: fewest slip and slide events summed over the ten seeds, ties to the highest mean utilisation. Events summed
#: (traction + braking) / mean utilisation: none 53 + 9 / 0.8351, 3 % 0 + 9 / 0.8310, 4 % 0 + 10 / 0.8331,
#: 5 % 0 + 9 / 0.8339, 6 % 0 + 8 / 0.8342, 8 % 0 + 8 / 0.8346, 12 % 15 + 8 / 0.8347 (2-core AMD EPYC).
SLIP_GUARD = SlipGuard(0.08)


class GuardedProtection(Wrapper):
    """Any traction agent under a slip guard (see the module docstring)."""

    kind = "guarded"
    task = "traction"
    setting = "guard"
    needs_training = False

    def __init__(self, agent: Agent, guard: SlipGuard) -> None:
        if agent.task != "traction":
            raise AgentError(f"a slip guard limits a traction command; {agent.kind!r} answers {agent.task!r}")
        if not isinstance(guard, SlipGuard):
            raise AgentError(f"a guarded protection needs a SlipGuard, got {type(guard).__name__}")
        if isinstance(agent, GuardedProtection):
            raise AgentError("a guarded agent does not wrap another guarded agent")
        super().__init__(agent.feature_names)
        self.agent = agent
        self.guard = guard
        self.env_model = agent.env_model
        options = getattr(agent, "env_options", None)
        if isinstance(options, dict):  # a learned protection's mode and reward (the rules have none)
            self.env_options = dict(options)
        inner_interval = agent.required_env_options.get("decision_interval", guard.decision_interval)
        if inner_interval != guard.decision_interval:
            raise AgentError(f"a slip guard deciding every {guard.decision_interval} s cannot guard {agent.kind!r}, "
                             f"which decides every {inner_interval} s")
        for name in ("creepage_left_percent", "creepage_right_percent"):
            if name not in agent.feature_names:
                raise AgentError(f"a slip guard reads the observation's {name!r}, which {agent.kind!r} does not see")
        self._limit = np.ones(0)  # per episode: the guard's limit on the demand multiplier
        self._applied = np.ones(0)  # per episode: the multiplier applied at the previous decision

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        inner = np.asarray(self.agent.predict(values, episode_start=episode_start, info=info), np.float64)
        inner = inner.reshape(len(values))
        if not np.all(np.isfinite(inner)):
            raise AgentError(f"{self.agent.kind!r} under the slip guard returned a non-finite command")
        start = episode_mask(episode_start, len(values))
        if self._limit.shape != (len(values),):
            self._limit, self._applied = np.ones(len(values)), np.ones(len(values))
        self._limit[start], self._applied[start] = 1.0, 1.0
        g = self.guard
        self._limit = cut_and_reapply(self._limit, self._applied, wheel_creepage(values, self.feature_names),
                                      g.threshold, g.cut, g.recovery, g.decision_interval)
        # actions are 2 m - 1 for a multiplier m of the demand
        self._applied = np.minimum((np.clip(inner, -1.0, 1.0) + 1.0) / 2.0, self._limit)
        actions = (2.0 * self._applied - 1.0).astype(np.float32).reshape(-1, 1)
        return actions[0] if single else actions

    def describe(self) -> str:
        g = self.guard
        return (f"{self.agent.describe()}; under a slip guard (the applied command cut x{g.cut:g} above "
                f"{g.threshold:.1%} measured wheel creepage, recovery {g.recovery:g}/s)")

    @property
    def required_env_options(self) -> dict[str, Any]:
        """The wrapped agent's, and the decision interval the guard's recovery assumes."""
        return {**self.agent.required_env_options, "decision_interval": self.guard.decision_interval}

    def settings(self) -> dict[str, Any]:
        return {"guard": self.guard.to_json(), "inner": INNER_FOLDER}

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> "Agent":
        inner = cls._load_inner(folder, settings)
        agent = cls(inner, SlipGuard.from_json(settings["guard"]))
        agent.check_features(feature_names)
        return agent


def guarded(agent: Agent, guard: SlipGuard | None) -> Agent:
    """``agent`` under ``guard``, or ``agent`` itself when ``guard`` is None."""
    return agent if guard is None else GuardedProtection(agent, guard)


def guarded_name(name: str) -> str:
    """Display name of a guarded agent: "NAME+guard", or "KIND+guard/seed-N" for a sweep's "KIND/seed-N" (so that
    evaluate.py's over-seeds summary groups the guarded seeds)."""
    if "/seed-" in name:
        kind, seed = name.split("/seed-", 1)
        return f"{kind}+guard/seed-{seed}"
    return f"{name}+guard"


def with_guard(agents: Mapping[str, Agent], guard: SlipGuard) -> dict[str, Agent]:
    """``agents`` with, after each learned protection (a trained traction agent), that protection under
    ``guard`` (:func:`guarded_name`); the rules are left as they are."""
    out: dict[str, Agent] = {}
    for name, agent in agents.items():
        out[name] = agent
        if agent.task == "traction" and agent.needs_training:
            held = guarded_name(name)
            if held in agents or held in out:
                raise AgentError(f"{held!r} is already an agent's name")
            out[held] = GuardedProtection(agent, guard)
    return out
