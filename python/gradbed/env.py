"""``gradbed.LongitudinalEnv``: a Gymnasium environment over a gradbed scenario.

The agent is the speed controller. Each step is one control period of the scenario's
closed loop (10 ms at the default 100 Hz); the plant, the sensors and the planner are
gradbed's, exactly as in ``gradbed run``.

Observation (``Box(-inf, inf, (6,), float64)``), what a controller may see, never the
ground truth:

    0  speed_mps          measured speed (wheel encoders + IMU), m/s
    1  accel_mps2         measured longitudinal acceleration, m/s^2
    2  grade_rad          grade estimate, rad (uphill positive)
    3  plan_target_mps    the current plan's target speed V_T, m/s
    4  plan_time_left_s   time left of the plan's horizon T, s
    5  reference_mps      the planner's reference speed now, m/s

Action: ``Box(-1, 1, (1,))``: positive is accelerator travel, negative brake travel
(``action="signed"``, the default); or ``Box(0, 1, (2,))``, ``(pedal, brake)``
(``action="pedals"``).

Reward, per step (``info["reward_terms"]`` holds the three terms before weighting)::

    reward = -(speed_weight    * min((e / speed_scale_mps)^2, term_clip)
               + jerk_weight     * min((j / jerk_scale_mps3)^2, term_clip)
               + reversal_weight * r)

with ``e`` the reference minus the *true* speed (m/s), ``j`` the true acceleration's
change over the step divided by the step (m/s^3), and ``r`` 1 when the action switches
between accelerator and brake (a pedal/brake reversal), else 0. Defaults: scales 2 m/s
and 50 m/s^3, ``term_clip`` 16 (each term saturates at 4 scales: 8 m/s, 200 m/s^3;
``None``: no clip), weights 1, 1, 0.1. So each term is of order 1 for a poor
controller and well below 1 for a good one. Measured per step on the 20 s set-point at
100 Hz (python/README.md, "Reward"): in speed, standing still costs 4, rolling back
down the hill with no pedal 8.3, the test suite's PI 0.39 (0.16 from 8 s on, past its
climb to 4 m/s); in jerk, bang-bang pedal/brake 4.1, the PI 0.0007; a uniformly random
action reverses on 53 % of the steps (0.05). The clip keeps one outlier step (a
kerb's jerk) from outweighing an episode. A return is a sum over steps, so it scales
with ``control_rate_hz`` and ``duration_s``.

The reward used to be unscaled, ``-(e^2 + 0.001 j^2 + 0.1 r)`` (about -3,100 for the
PI's 20 s episode, -32,000 standing still); ``speed_scale_mps=1, jerk_scale_mps3=1,
term_clip=None, jerk_weight=0.001`` gives it exactly.

Episodes end at the scenario's end (``truncated``) or at a physics failure
(``terminated``, the reason in ``info["error"]``). ``reset(seed=s)`` is reproducible:
the sensor noise's seed derives from ``s``.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._gradbed import NativeEnv

OBSERVATION_NAMES = (
    "speed_mps",
    "accel_mps2",
    "grade_rad",
    "plan_target_mps",
    "plan_time_left_s",
    "reference_mps",
)


class LongitudinalEnv(gym.Env):
    """A gradbed scenario as a Gymnasium environment (see the module's docstring)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        vehicle: str = "e2o",
        terrain: Optional[str] = None,
        scenario: str = "set-point",
        control_rate_hz: Optional[float] = None,
        physics_rate_hz: Optional[float] = None,
        duration_s: Optional[float] = None,
        initial_speed_mps: Optional[float] = None,
        data_dir: Optional[str] = None,
        action: str = "signed",
        speed_weight: float = 1.0,
        jerk_weight: float = 1.0,
        reversal_weight: float = 0.1,
        speed_scale_mps: float = 2.0,
        jerk_scale_mps3: float = 50.0,
        term_clip: Optional[float] = 16.0,
        render_mode: Optional[str] = None,
        air_density_kgpm3: Optional[float] = None,
    ):
        if action not in ("signed", "pedals"):
            raise ValueError(f"action = {action!r}: must be 'signed' or 'pedals'")
        self._native = NativeEnv(
            str(vehicle),
            None if terrain is None else str(terrain),
            str(scenario),
            control_rate_hz,
            physics_rate_hz,
            duration_s,
            initial_speed_mps,
            None if data_dir is None else os.fspath(data_dir),
            air_density_kgpm3,
        )
        self.action_kind = action
        self.weights = (float(speed_weight), float(jerk_weight), float(reversal_weight))
        if not (speed_scale_mps > 0.0 and jerk_scale_mps3 > 0.0):
            raise ValueError(f"speed_scale_mps = {speed_scale_mps}, jerk_scale_mps3 = {jerk_scale_mps3}: must be > 0")
        if term_clip is not None and not term_clip > 0.0:
            raise ValueError(f"term_clip = {term_clip}: must be > 0 (or None, no clip)")
        self.scales = (float(speed_scale_mps), float(jerk_scale_mps3))
        self.term_clip = np.inf if term_clip is None else float(term_clip)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBSERVATION_NAMES),), dtype=np.float64)
        if action == "signed":
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        else:
            self.action_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float64)
        self._accel_mps2 = 0.0
        self._t_s = 0.0
        self._sign = 0

    def _pedals(self, action) -> Tuple[float, float]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if self.action_kind == "signed":
            u = float(np.clip(a[0], -1.0, 1.0))
            return (u, 0.0) if u >= 0.0 else (0.0, -u)
        return float(np.clip(a[0], 0.0, 1.0)), float(np.clip(a[1], 0.0, 1.0))

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        run_seed = int(self.np_random.integers(0, 2**63 - 1))
        observation, speed_error_mps, accel_mps2, t_s = self._native.reset(run_seed)
        self._accel_mps2, self._t_s, self._sign = accel_mps2, t_s, 0
        info = {"t_s": t_s, "seed": run_seed, "speed_error_mps": speed_error_mps}
        return np.asarray(observation, dtype=np.float64), info

    def step(self, action):
        pedal, brake = self._pedals(action)
        (observation, speed_error_mps, accel_mps2, t_s), done, why = self._native.step(pedal, brake)
        dt_s = max(t_s - self._t_s, 1e-9)
        jerk = (accel_mps2 - self._accel_mps2) / dt_s if t_s > self._t_s else 0.0
        sign = 1 if pedal > 0.0 else (-1 if brake > 0.0 else 0)
        reversal = 1.0 if sign != 0 and self._sign != 0 and sign != self._sign else 0.0
        if sign != 0:
            self._sign = sign
        self._accel_mps2, self._t_s = accel_mps2, t_s
        w_speed, w_jerk, w_reversal = self.weights
        speed_term = min((speed_error_mps / self.scales[0]) ** 2, self.term_clip)
        jerk_term = min((jerk / self.scales[1]) ** 2, self.term_clip)
        reward = -(w_speed * speed_term + w_jerk * jerk_term + w_reversal * reversal)
        terminated = bool(done and why is not None)
        truncated = bool(done and why is None)
        info: Dict[str, Any] = {
            "t_s": t_s,
            "speed_error_mps": speed_error_mps,
            "pedal": pedal,
            "brake": brake,
            "reward_terms": {"speed": speed_term, "jerk": jerk_term, "reversal": reversal},
        }
        if why is not None:
            info["error"] = why
        return np.asarray(observation, dtype=np.float64), float(reward), terminated, truncated, info

    def close(self):
        self._native.close()
