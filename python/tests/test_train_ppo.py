"""examples/python/train_ppo.py: a short PPO run on the set-point scenario improves the
deterministic policy's return by a wide margin, and the same seed gives the same run."""

import importlib.util
import json
import pathlib

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from gradbed.env import LongitudinalEnv  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]


def load_example():
    """The example as a module (examples/ is not a package)."""
    spec = importlib.util.spec_from_file_location("train_ppo", REPO / "examples" / "python" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def short_env():
    """The set-point scenario cut to 10 s, at the example's 10 Hz: 100 steps an episode."""
    return LongitudinalEnv(data_dir=REPO, duration_s=10.0, control_rate_hz=10.0)


def test_a_short_training_run_learns_to_track():
    """20,000 steps (200 episodes of 10 s). Measured over seeds 0-11: the untrained
    policy's return -695 to -751 (RMS speed error 5.3-5.5 m/s: it rolls back down the
    hill), the trained one's -61 to -115 (1.56-2.15 m/s, the test suite's PI 1.50);
    a policy that only learns to brake and stand still gets -400 (4.0 m/s). The bounds:
    the return at least 70 % better than untrained, the RMS error below 2.6 m/s."""
    ppo = load_example()
    untrained, _ = ppo.train(short_env, 0, seed=0)
    policy, history = ppo.train(short_env, 20_000, seed=0)
    env = short_env()
    before, after = ppo.evaluate(untrained, env, seed=12345), ppo.evaluate(policy, env, seed=12345)
    env.close()
    print(f"before {before}, after {after}, last iteration {history[-1]}")
    assert after["return"] > 0.3 * before["return"], (before, after)
    assert after["rms_speed_error_mps"] < 2.6, after
    assert history[-1]["mean_return"] > history[0]["mean_return"], (history[0], history[-1])


def test_the_same_seed_gives_the_same_run():
    """Three iterations twice with seed 5: identical histories and parameters, bit for
    bit; seed 6 gives another run."""
    ppo = load_example()
    (pa, ha), (pb, hb) = ppo.train(short_env, 3072, seed=5), ppo.train(short_env, 3072, seed=5)
    _, hc = ppo.train(short_env, 3072, seed=6)
    assert len(ha) == 3 and ha == hb
    assert all(np.array_equal(pa.net.params[k], pb.net.params[k]) for k in pa.net.params)
    assert np.array_equal(pa.norm.mean, pb.norm.mean) and np.array_equal(pa.norm.var, pb.norm.var)
    assert ha != hc


def test_a_saved_policy_reads_back(tmp_path):
    """Policy.to_dict through JSON and Policy.from_dict: the same actions."""
    ppo = load_example()
    policy, _ = ppo.train(short_env, 1024, seed=1)
    path = tmp_path / "policy.json"
    path.write_text(json.dumps(policy.to_dict()))
    again = ppo.Policy.from_dict(json.loads(path.read_text()))
    obs = np.array([1.0, 0.2, 0.04, 4.0, 0.49, 4.0])
    np.testing.assert_array_equal(policy.mean_action(obs), again.mean_action(obs))
