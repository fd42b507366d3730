#!/usr/bin/env python3
"""PPO on ``gradbed.LongitudinalEnv`` with numpy only (no torch, no stable-baselines3).

    python examples/python/train_ppo.py --steps 40000 --seed 0 --out policy.json

learns a speed controller for the set-point scenario (a step to 4 m/s at t = 0, then
hold it, over the default terrain's hill: 4.4 % uphill first) from the env's scaled
reward, in 12-16 s on two cores. What it is:

- policy: a Gaussian; its mean a one-hidden-layer tanh network (16 units) of the
  normalised observation, its log standard deviation a learned constant (starting at
  0: std 1); the env clips the sampled action to its box;
- observation normalisation: a running mean and variance, updated after each rollout
  from that rollout's observations: (obs - mean) / sqrt(var + 1e-8), clipped to +-10;
- value function: linear in the quadratic features of the normalised observation,
  refitted by ridge least squares after each rollout (no step size, so it follows
  returns of any scale at once);
- advantages: GAE(lambda) over each rollout, bootstrapped from the value of the next
  observation at the rollout's end and at a truncation (the scenario's end), not after
  a termination (a physics failure);
- update: the clipped surrogate objective, several epochs of shuffled minibatches,
  per-minibatch advantage normalisation, the gradient clipped by global norm, Adam;
- one ``--seed`` seeds the initialisation, the sampling, the shuffling and the env's
  resets (so its sensor noise): the same seed gives the same run bit for bit.

Two choices matter, both measured (python/README.md, "Training"): the env runs at
``--control-rate-hz 10`` (the planner's rate) rather than its default 100 Hz (at
100 Hz 40,000 steps learned nothing, presumably because one 10 ms action changes the
speed too little for the advantage to see it); and the policy starts with std 1
around a zero mean, so that exploration reaches the sustained pedal the uphill start
needs (a constant 0.55 leaves the car standing, a brake of 0.05 holds it; from std
0.3 it learned only to brake and stand).

It prints each iteration's mean return of the episodes that ended in it, and at the
end the deterministic policy's (the mean action's) return and RMS speed error on one
evaluation episode, next to the untrained policy's on the same episode. ``--out``
saves the policy (network weights and the normaliser) as JSON; ``Policy.from_dict``
reads it back, ``Policy.mean_action(obs)`` is then the controller (at the rate it
trained at).

Importable (python/tests/test_train_ppo.py loads it by path): ``train``, ``evaluate``,
``Policy``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from typing import Callable, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[2]
LOG_2PI = float(np.log(2.0 * np.pi))


class RunningNorm:
    """Running mean and variance of observations (Chan et al.'s parallel update)."""

    def __init__(self, size: int):
        self.mean = np.zeros(size)
        self.var = np.ones(size)
        self.count = 1e-4

    def update(self, batch: np.ndarray) -> None:
        """Fold a batch of observations (rows) into the running moments."""
        n = batch.shape[0]
        delta = batch.mean(axis=0) - self.mean
        total = self.count + n
        m2 = self.var * self.count + batch.var(axis=0) * n + delta**2 * self.count * n / total
        self.mean = self.mean + delta * n / total
        self.var = m2 / total
        self.count = total

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.mean) / np.sqrt(self.var + 1e-8), -10.0, 10.0)


class MLP:
    """One hidden tanh layer, a linear output: ``y = tanh(x W1 + b1) W2 + b2``."""

    def __init__(self, n_in: int, n_hidden: int, n_out: int, rng: np.random.Generator, out_scale: float):
        # Gaussian weights of variance 1 / fan-in; out_scale 0.01 for the policy keeps
        # its initial mean near zero (the usual choice in PPO implementations).
        self.params = {
            "W1": rng.normal(0.0, 1.0 / np.sqrt(n_in), (n_in, n_hidden)),
            "b1": np.zeros(n_hidden),
            "W2": rng.normal(0.0, out_scale / np.sqrt(n_hidden), (n_hidden, n_out)),
            "b2": np.zeros(n_out),
        }

    def forward(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The output for the rows of ``x`` and the hidden activations (for backward)."""
        h = np.tanh(x @ self.params["W1"] + self.params["b1"])
        return h @ self.params["W2"] + self.params["b2"], h

    def backward(self, x: np.ndarray, h: np.ndarray, grad_y: np.ndarray) -> Dict[str, np.ndarray]:
        """The gradients of a loss with respect to the parameters, given dloss/dy."""
        p = self.params
        grad_h = (grad_y @ p["W2"].T) * (1.0 - h**2)
        return {"W1": x.T @ grad_h, "b1": grad_h.sum(axis=0), "W2": h.T @ grad_y, "b2": grad_y.sum(axis=0)}


class Adam:
    """Adam over a dict of arrays, updated in place."""

    def __init__(self, params: Dict[str, np.ndarray], lr: float, betas=(0.9, 0.999), eps: float = 1e-8):
        self.params, self.lr, self.betas, self.eps = params, lr, betas, eps
        self.m = {k: np.zeros_like(v) for k, v in params.items()}
        self.v = {k: np.zeros_like(v) for k, v in params.items()}
        self.t = 0

    def step(self, grads: Dict[str, np.ndarray]) -> None:
        """One descent step along ``grads``."""
        self.t += 1
        b1, b2 = self.betas
        for k, g in grads.items():
            self.m[k] = b1 * self.m[k] + (1.0 - b1) * g
            self.v[k] = b2 * self.v[k] + (1.0 - b2) * g**2
            m_hat = self.m[k] / (1.0 - b1**self.t)
            v_hat = self.v[k] / (1.0 - b2**self.t)
            self.params[k] -= self.lr * m_hat / (np.sqrt(v_hat) + self.eps)


def clip_by_global_norm(grads: Dict[str, np.ndarray], max_norm: float) -> Dict[str, np.ndarray]:
    """``grads`` scaled down so that their joint L2 norm is at most ``max_norm``."""
    norm = float(np.sqrt(sum(float((g**2).sum()) for g in grads.values())))
    if norm <= max_norm:
        return grads
    return {k: g * (max_norm / norm) for k, g in grads.items()}


class QuadraticValue:
    """A value function linear in the quadratic features of the normalised observation
    (1, x_i, x_i x_j for i <= j), fitted by ridge-regularised least squares: no step
    size, so it follows returns of any scale from the first fit."""

    def __init__(self, n_obs: int, ridge: float = 1e-3):
        self.rows, self.cols = np.triu_indices(n_obs)
        self.weights = np.zeros(1 + n_obs + len(self.rows))
        self.ridge = ridge

    def features(self, x: np.ndarray) -> np.ndarray:
        """The feature rows of normalised observations ``x`` (rows)."""
        return np.hstack([np.ones((x.shape[0], 1)), x, x[:, self.rows] * x[:, self.cols]])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.features(x) @ self.weights

    def fit(self, x: np.ndarray, targets: np.ndarray) -> None:
        """Least squares of ``targets`` on the features of ``x``, ridge ``ridge * len(x)``."""
        phi = self.features(x)
        a = phi.T @ phi + self.ridge * len(x) * np.eye(phi.shape[1])
        self.weights = np.linalg.solve(a, phi.T @ targets)


class Policy:
    """The Gaussian policy: an observation normaliser, a mean network and a log std."""

    def __init__(self, n_obs: int, n_act: int, hidden: int, rng: np.random.Generator, init_log_std: float):
        self.norm = RunningNorm(n_obs)
        self.net = MLP(n_obs, hidden, n_act, rng, out_scale=0.01)
        self.net.params["log_std"] = np.full(n_act, float(init_log_std))

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (the Gaussian's mean) for one raw observation."""
        return self.net.forward(self.norm(obs)[None, :])[0][0]

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray, float]:
        """For one raw observation: its normalised form, a sampled action and its log-probability."""
        x = self.norm(obs)
        mu = self.net.forward(x[None, :])[0][0]
        log_std = self.net.params["log_std"]
        action = mu + np.exp(log_std) * rng.standard_normal(mu.shape)
        return x, action, float(gaussian_log_prob(action, mu, log_std))

    def to_dict(self) -> Dict[str, object]:
        """The policy as plain lists (JSON)."""
        return {
            "params": {k: v.tolist() for k, v in self.net.params.items()},
            "obs_mean": self.norm.mean.tolist(),
            "obs_var": self.norm.var.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Dict[str, object]) -> "Policy":
        """The policy ``to_dict`` wrote."""
        params = {k: np.asarray(v, dtype=np.float64) for k, v in d["params"].items()}
        n_obs, hidden = params["W1"].shape
        policy = cls(n_obs, params["W2"].shape[1], hidden, np.random.default_rng(0), 0.0)
        policy.net.params = params
        policy.norm.mean = np.asarray(d["obs_mean"], dtype=np.float64)
        policy.norm.var = np.asarray(d["obs_var"], dtype=np.float64)
        return policy


def gaussian_log_prob(action: np.ndarray, mu: np.ndarray, log_std: np.ndarray) -> np.ndarray:
    """The diagonal Gaussian's log-density, summed over the last axis."""
    z = (action - mu) / np.exp(log_std)
    return (-0.5 * z**2 - log_std - 0.5 * LOG_2PI).sum(axis=-1)


def gae(rewards, values, next_values, ends, bootstrap, gamma: float, lam: float) -> np.ndarray:
    """GAE(lambda) advantages of one rollout.

    ``values[t]`` is V(s_t) and ``next_values[t]`` V(s_{t+1}) (for a truncation, the
    episode's last observation); ``ends[t]`` marks the last step of an episode and of
    the rollout, ``bootstrap[t]`` whether V(s_{t+1}) counts there (False after a
    termination)."""
    adv = np.zeros_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        delta = rewards[t] + gamma * next_values[t] * bootstrap[t] - values[t]
        running = delta + gamma * lam * (0.0 if ends[t] else running)
        adv[t] = running
    return adv


def train(
    env_fn: Callable[[], gym.Env],
    steps: int,
    seed: int,
    rollout_steps: int = 1024,
    epochs: int = 10,
    minibatch: int = 256,
    lr: float = 1e-3,
    gamma: float = 0.95,
    lam: float = 0.95,
    clip: float = 0.2,
    max_grad_norm: float = 0.5,
    hidden: int = 16,
    init_log_std: float = 0.0,
    log: Optional[Callable[[Dict[str, float]], None]] = None,
) -> Tuple[Policy, List[Dict[str, float]]]:
    """Train a PPO policy for ``steps`` env steps (rounded up to whole rollouts of
    ``rollout_steps``; ``steps=0`` gives the untrained, initial policy).

    ``env_fn()`` builds the env (a ``gymnasium.Env`` with ``Box`` observation and
    action spaces); episodes run on across rollouts. Returns the policy and the
    history, one entry per iteration: ``steps`` (env steps so far), ``episodes`` (how
    many ended in the iteration), ``mean_return`` (theirs, NaN if none), ``std`` (the
    policy's mean standard deviation after the update) and ``clip_fraction`` (the
    share of the last epoch's samples whose gradient the clip removed). ``log`` is
    called with each entry as it is made."""
    rng = np.random.default_rng(seed)
    env = env_fn()
    n_obs = env.observation_space.shape[0]
    n_act = env.action_space.shape[0]
    policy = Policy(n_obs, n_act, hidden, rng, init_log_std)
    value = QuadraticValue(n_obs)
    optimizer = Adam(policy.net.params, lr)

    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    episode_return, history, done_steps = 0.0, [], 0
    while done_steps < steps:
        raw = np.zeros((rollout_steps, n_obs))  # observations as the env gave them
        xs = np.zeros((rollout_steps, n_obs))  # ... normalised as the policy saw them
        next_raw = np.zeros((rollout_steps, n_obs))
        acts = np.zeros((rollout_steps, n_act))
        logps, rewards = np.zeros(rollout_steps), np.zeros(rollout_steps)
        ends = np.zeros(rollout_steps, dtype=bool)
        bootstrap = np.ones(rollout_steps)
        returns: List[float] = []
        for t in range(rollout_steps):
            raw[t] = obs
            xs[t], acts[t], logps[t] = policy.sample(obs, rng)
            obs, reward, terminated, truncated, _ = env.step(acts[t])
            rewards[t], next_raw[t] = reward, obs
            episode_return += reward
            if terminated or truncated:
                returns.append(episode_return)
                episode_return = 0.0
                ends[t], bootstrap[t] = True, 0.0 if terminated else 1.0
                obs, _ = env.reset()
        ends[-1] = True
        done_steps += rollout_steps

        values, next_values = value(xs), value(policy.norm(next_raw))
        adv = gae(rewards, values, next_values, ends, bootstrap, gamma, lam)
        targets = adv + values

        for _ in range(epochs):
            clipped = []
            order = rng.permutation(rollout_steps)
            for start in range(0, rollout_steps, minibatch):
                i = order[start : start + minibatch]
                x, a = xs[i], acts[i]
                a_hat = (adv[i] - adv[i].mean()) / (adv[i].std() + 1e-8)
                # Minimise -mean(min(r A, clip(r, 1 - clip, 1 + clip) A)), r = pi(a|x) / pi_old(a|x):
                # a sample's gradient is -A r dlogp where the unclipped term is the smaller, else 0.
                mu, h = policy.net.forward(x)
                log_std = policy.net.params["log_std"]
                ratio = np.exp(gaussian_log_prob(a, mu, log_std) - logps[i])
                active = np.where(a_hat > 0.0, ratio < 1.0 + clip, ratio > 1.0 - clip)
                clipped.append(1.0 - active.mean())
                grad_logp = -(a_hat * ratio * active) / len(i)
                var = np.exp(2.0 * log_std)
                grads = policy.net.backward(x, h, grad_logp[:, None] * (a - mu) / var)
                grads["log_std"] = (grad_logp[:, None] * ((a - mu) ** 2 / var - 1.0)).sum(axis=0)
                optimizer.step(clip_by_global_norm(grads, max_grad_norm))
        policy.norm.update(raw)
        # Fitted on the updated normalisation, the one the next rollout's inputs have.
        value.fit(policy.norm(raw), targets)

        entry = {
            "steps": float(done_steps),
            "episodes": float(len(returns)),
            "mean_return": float(np.mean(returns)) if returns else float("nan"),
            "std": float(np.exp(policy.net.params["log_std"]).mean()),
            "clip_fraction": float(np.mean(clipped)),
        }
        history.append(entry)
        if log is not None:
            log(entry)
    env.close()
    return policy, history


def evaluate(policy: Policy, env, seed: int) -> Dict[str, float]:
    """One episode of the deterministic policy (the mean action, clipped to the action
    box): its return, RMS speed error (m/s, ``info["speed_error_mps"]``) and steps."""
    obs, _ = env.reset(seed=seed)
    total, squared, steps = 0.0, 0.0, 0
    low, high = env.action_space.low, env.action_space.high
    while True:
        obs, reward, terminated, truncated, info = env.step(np.clip(policy.mean_action(obs), low, high))
        total += reward
        squared += info["speed_error_mps"] ** 2
        steps += 1
        if terminated or truncated:
            return {"return": total, "rms_speed_error_mps": float(np.sqrt(squared / steps)), "steps": float(steps)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=40_000, help="env steps to train for (default 40000)")
    parser.add_argument("--seed", type=int, default=0, help="seeds everything (default 0)")
    parser.add_argument("--duration-s", type=float, help="episode length, s (default: the scenario's, 20 s for set-point)")
    parser.add_argument("--control-rate-hz", type=float, default=10.0, help="env steps per second (default 10)")
    parser.add_argument("--scenario", default="set-point", help="the env's scenario (default set-point)")
    parser.add_argument("--data-dir", default=str(REPO), help="gradbed's data dir (default: this repository)")
    parser.add_argument("--out", help="save the trained policy here (JSON)")
    args = parser.parse_args()

    from gradbed.env import LongitudinalEnv

    def env_fn():
        return LongitudinalEnv(
            data_dir=args.data_dir,
            scenario=args.scenario,
            duration_s=args.duration_s,
            control_rate_hz=args.control_rate_hz,
        )

    start = time.perf_counter()

    def log(entry):
        print(
            f"steps {entry['steps']:7.0f}  episodes {entry['episodes']:2.0f}  mean return {entry['mean_return']:9.1f}"
            f"  std {entry['std']:.3f}  clip {entry['clip_fraction']:.2f}  ({time.perf_counter() - start:.0f} s)",
            flush=True,
        )

    # The untrained policy: the same initialisation train() starts from.
    untrained, _ = train(env_fn, 0, args.seed)
    policy, _ = train(env_fn, args.steps, args.seed, log=log)
    env = env_fn()
    eval_seed = args.seed + 1_000_000
    before, after = evaluate(untrained, env, eval_seed), evaluate(policy, env, eval_seed)
    env.close()
    print(f"deterministic policy, evaluation episode (seed {eval_seed}, {after['steps']:.0f} steps):")
    print(f"  untrained: return {before['return']:9.1f}  RMS speed error {before['rms_speed_error_mps']:.3f} m/s")
    print(f"  trained:   return {after['return']:9.1f}  RMS speed error {after['rms_speed_error_mps']:.3f} m/s")
    if args.out:
        pathlib.Path(args.out).write_text(json.dumps(policy.to_dict()) + "\n")
        print(f"policy saved to {args.out}")


if __name__ == "__main__":
    main()
