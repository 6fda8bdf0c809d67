"""stable-baselines3's SubprocVecEnv as a client, run as its users would: a script that does not import
wheelrail_env, workers started by "spawn" or "forkserver" (fresh interpreters that import nothing of ours).
Gymnasium 1.x loads no plugins, so only the module-prefixed id registers the ids in such a worker."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import gymnasium
import pytest

SCRIPT = textwrap.dedent('''
    import sys

    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv


    def main(start_method):
        env = make_vec_env("wheelrail_env:WheelRail/AdhesionEstimation-v0", n_envs=2, seed=0,
                           env_kwargs={"episode_seconds": 2.0}, vec_env_cls=SubprocVecEnv,
                           vec_env_kwargs={"start_method": start_method})
        try:
            observations = env.reset()
            episodes = terminal_observations = 0
            for step in range(150):  # 2 x 150 = 300 steps: each worker ends 7 episodes of 20 decisions
                observations, rewards, dones, infos = env.step(np.array([step % 4] * 2))
                episodes += int(dones.sum())
                terminal_observations += sum("terminal_observation" in info for info in infos)
            assert terminal_observations == episodes
            assert "wheelrail_env" not in sys.modules, "the parent imported wheelrail_env"
            print(observations.shape, episodes)
        finally:
            env.close()


    if __name__ == "__main__":
        main(sys.argv[1])
''')


@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_subproc_vec_env_workers_make_the_prefixed_id(start_method, tmp_path):
    script = tmp_path / "train_script.py"
    script.write_text(SCRIPT)
    result = subprocess.run([sys.executable, str(script), start_method], capture_output=True, text=True,
                            timeout=240, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip() == "(2, 8) 14"


def test_gymnasium_still_loads_no_plugin_envs():
    """Why the prefixed id is needed: gymnasium 1.x dropped 0.2x's ``load_plugin_envs`` (entry points of group
    "gymnasium.envs"). Should it come back, register the ids through an entry point and drop the prefix."""
    assert not hasattr(gymnasium.envs.registration, "load_plugin_envs")
