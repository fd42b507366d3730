"""gradbed.LongitudinalEnv: Gymnasium's own checks, reproducibility, episode ends, a
vector env, and equivalence with Experiment.run."""

import pathlib
import time

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import gradbed  # noqa: E402  (registers gradbed/Longitudinal-v0)
from gradbed.env import LongitudinalEnv  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]


def pi_action(obs, state, dt_s=0.01, kp=0.25, ki=0.05):
    """The PI of test_experiment.py, on the observation (the plan's target)."""
    error = obs[3] - obs[0]
    state["i"] = min(max(state.get("i", 0.0) + error * dt_s, -20.0), 20.0)
    return kp * error + ki * state["i"]


def test_gymnasiums_env_checker_passes():
    """gymnasium.utils.env_checker.check_env finds nothing wrong."""
    from gymnasium.utils.env_checker import check_env

    env = LongitudinalEnv(data_dir=REPO)
    check_env(env, skip_render_check=True)
    env.close()


def test_reset_with_a_seed_is_reproducible():
    """The same seed and actions give the same observations and rewards, bit for bit;
    another seed gives other sensor noise."""

    def episode(seed, steps=300):
        env = LongitudinalEnv(data_dir=REPO)
        obs, _ = env.reset(seed=seed)
        out, state = [obs], {}
        for _ in range(steps):
            obs, reward, terminated, truncated, _ = env.step([np.clip(pi_action(obs, state), -1, 1)])
            out.append(np.append(obs, reward))
        env.close()
        return out

    a, b, c = episode(7), episode(7), episode(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_an_episode_is_the_experiments_run():
    """Driving the env with a PI on its observation gives exactly the measured speeds
    of Experiment.run with the same PI and the episode's seed, and the episode ends
    truncated at the scenario's end (20 s: 2,000 control steps)."""
    env = LongitudinalEnv(data_dir=REPO)
    obs, info = env.reset(seed=3)
    speeds, state, steps = [obs[0]], {}, 0
    start = time.perf_counter()
    while True:
        obs, reward, terminated, truncated, info = env.step([np.clip(pi_action(obs, state), -1, 1)])
        steps += 1
        if terminated or truncated:
            break
        speeds.append(obs[0])
    wall_s = time.perf_counter() - start
    print(f"env: {steps / wall_s:.0f} steps/s ({steps} steps)")
    assert truncated and not terminated, info
    assert steps == 2000

    class PI:
        def reset(self):
            self.state = {}

        def on_plan(self, plan, m):
            self.target = plan["target_mps"]

        def step(self, m, dt_s):
            u = pi_action([m["speed_mps"], 0, 0, self.target], self.state)
            u = min(max(u, -1.0), 1.0)
            return (u, 0.0) if u >= 0 else (0.0, -u)

    seed = env.reset(seed=3)[1]["seed"]
    env.close()
    run = gradbed.Experiment(data_dir=REPO, seed=seed).run(PI())
    measured = run.trace["v_meas_mps"]
    assert len(measured) == 2001
    np.testing.assert_array_equal(np.array(speeds), measured[: len(speeds)])


def test_a_physics_failure_terminates_the_episode(tmp_path):
    """A car coasting at 20 m/s into a 0.2 m kerb crashes: the episode ends terminated,
    with the reason in info["error"]."""
    rows = ["distance_m,elevation_m"] + [f"{float(i)},{0.2 if i > 100 else 0.0}" for i in range(700)]
    (tmp_path / "kerb.csv").write_text("\n".join(rows) + "\n")
    terrain = tmp_path / "kerb.toml"
    terrain.write_text(
        'description = "a kerb"\ncell_size_m = 0.1\nstart_station_m = 30.0\n'
        '[surface]\nname = "dry"\nfriction_scale = 1.0\n[profile]\nkind = "csv"\npath = "kerb.csv"\n'
    )
    env = LongitudinalEnv(data_dir=REPO, terrain=str(terrain), scenario="cruise-60s", initial_speed_mps=20.0)
    env.reset(seed=0)
    for _ in range(6000):
        _, _, terminated, truncated, info = env.step([0.0])
        if terminated or truncated:
            break
    env.close()
    assert terminated and not truncated
    assert "crashed" in info["error"], info


def test_a_vector_env_and_make():
    """gymnasium.make("gradbed/Longitudinal-v0") builds it, and a SyncVectorEnv of two
    steps both."""
    env = gym.make("gradbed/Longitudinal-v0", data_dir=str(REPO), action="pedals")
    obs, _ = env.reset(seed=1)
    assert obs.shape == (6,)
    env.close()
    envs = gym.vector.SyncVectorEnv([lambda: LongitudinalEnv(data_dir=REPO) for _ in range(2)])
    obs, _ = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 6)
    for _ in range(20):
        obs, rewards, terminated, truncated, _ = envs.step(np.full((2, 1), 0.3))
    assert obs.shape == (2, 6) and rewards.shape == (2,)
    assert not np.array_equal(obs[0], obs[1])  # different seeds, different noise
    envs.close()


def test_bad_settings_and_actions_are_refused():
    """An unknown scenario raises GradbedError at construction; step before reset raises."""
    with pytest.raises(gradbed.GradbedError, match="no-such-scenario"):
        LongitudinalEnv(data_dir=REPO, scenario="no-such-scenario")
    env = LongitudinalEnv(data_dir=REPO)
    with pytest.raises(gradbed.GradbedError, match="reset"):
        env.step([0.1])
    env.close()


def test_the_reward_is_the_documented_formula():
    """Per step, reward = -(w_e min((e/s_e)^2, c) + w_j min((j/s_j)^2, c) + w_r r), the
    terms in info["reward_terms"]; scales 1, no clip and weights 1, 0.001, 0.1 give the
    old unscaled reward exactly. The same bang-bang run (jerks beyond 50 m/s^3, errors
    beyond 2 m/s) through the old form, the defaults and a clip of 1."""

    def episode(steps=1500, **kwargs):
        env = LongitudinalEnv(data_dir=REPO, **kwargs)
        obs, _ = env.reset(seed=4)
        rows = []
        for _ in range(steps):
            obs, reward, _, _, info = env.step([1.0 if obs[3] > obs[0] else -1.0])
            terms = info["reward_terms"]
            rows.append((reward, info["speed_error_mps"], terms["speed"], terms["jerk"], terms["reversal"]))
        env.close()
        return np.array(rows).T

    reward, e, e_sq, j_sq, r = episode(jerk_weight=0.001, speed_scale_mps=1.0, jerk_scale_mps3=1.0, term_clip=None)
    # The old code's arithmetic, Python floats (x ** 2 may differ from numpy's x * x by an ulp).
    np.testing.assert_array_equal(e_sq, [x**2 for x in e.tolist()])
    np.testing.assert_array_equal(reward, [-(x**2 + 0.001 * y + 0.1 * z) for x, y, z in zip(e.tolist(), j_sq, r)])
    assert j_sq.max() > 50.0**2 and e.max() > 2.0 and r.sum() > 10

    new = episode()
    np.testing.assert_array_equal(new[1], e)  # the same run
    np.testing.assert_array_equal(new[4], r)
    np.testing.assert_allclose(new[2], np.minimum((e / 2.0) ** 2, 16.0), rtol=1e-12)
    np.testing.assert_allclose(new[3], np.minimum(j_sq / 50.0**2, 16.0), rtol=1e-12)
    np.testing.assert_array_equal(new[0], -(new[2] + new[3] + 0.1 * new[4]))

    clipped = episode(term_clip=1.0)
    np.testing.assert_array_equal(clipped[2:4], np.minimum(new[2:4], 1.0))
    assert clipped[2].max() == 1.0 and clipped[3].max() == 1.0
