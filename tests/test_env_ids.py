"""The documented id for other processes, ``"slung:slung/Track-v0"``, works in worker processes
that have not imported slung: SB3's ``SubprocVecEnv`` (forkserver workers) and Gymnasium's
``AsyncVectorEnv``, driven from a script that imports slung nowhere (Gymnasium 1.x loads no
plugin entry points, so the plain ``"slung/Track-v0"`` is unknown there)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTED_ID = "slung:slung/Track-v0"

SCRIPT = f'''
import sys

def main():
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    options = {{"scenario": "paper-sim2", "time_limit": 0.5}}
    venv = make_vec_env({DOCUMENTED_ID!r}, n_envs=2, vec_env_cls=SubprocVecEnv, env_kwargs=options,
                        vec_env_kwargs={{"start_method": "forkserver"}})
    obs = venv.reset()
    obs, rewards, dones, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(2)]))
    venv.close()
    print("subproc", obs.shape, np.isfinite(obs).all())
    assert "slung" not in sys.modules, "only the workers import slung (through the module form)"

    envs = gym.make_vec({DOCUMENTED_ID!r}, num_envs=2, vectorization_mode="async", **options)
    obs, _ = envs.reset(seed=0)
    obs, rewards, terminated, truncated, _ = envs.step(envs.action_space.sample())
    envs.close()
    print("async", obs.shape, np.isfinite(obs).all())  # (its first env is made here, to read the spaces)

if __name__ == "__main__":
    main()
'''


def test_module_form_id_works_in_subprocvecenv_and_asyncvectorenv(tmp_path):
    from slung.envs import TrackEnv

    TrackEnv(scenario="paper-sim2").close()  # plans once into this session's cache, which the workers read
    script = tmp_path / "train.py"
    script.write_text(SCRIPT, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    lines = done.stdout.splitlines()
    assert any(line.startswith("subproc (2, ") and line.endswith("True") for line in lines), done.stdout
    assert any(line.startswith("async (2, ") and line.endswith("True") for line in lines), done.stdout
