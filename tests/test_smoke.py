import gymnasium as gym
import numpy as np


def test_thousand_random_episodes_without_exception():
    env = gym.make("MCA-LimitCycle-v0")
    rng = np.random.default_rng(0)
    outcomes = {"success": 0, "collision": 0, "out_of_bounds": 0, "timeout": 0}
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        while True:
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            assert np.isfinite(reward) and np.all(np.isfinite(obs))
            if terminated or truncated:
                break
        key = (
            "success"
            if info["is_success"]
            else "collision"
            if info["collision"]
            else "out_of_bounds"
            if info["out_of_bounds"]
            else "timeout"
        )
        outcomes[key] += 1
        obs, _ = env.reset()
    assert sum(outcomes.values()) == 1000
    assert outcomes["collision"] > 0  # random driving does hit things


def test_readme_quickstart_runs():
    """The README's Python block is code that works, not a sketch."""
    import re
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    (block, *_) = re.findall(r"```python\n(.*?)```", readme, re.S)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["record"].metrics.success and namespace["envs"].num_envs == 256
