#!/usr/bin/env python3
"""The reference point of issue 18: MuJoCo stepping the bench's car on the bench's road.

The same drive as `gradbed bench` (60 s at 1 kHz, the e2o at pedal 0.7 from rest on
terrains/undulating.toml), in MuJoCo with its cheapest wheel contact: a free chassis of
1250 kg with the e2o's inertias, four suspension slides (24 kN/m, 1.6 kN s/m, 0.25 m of
travel), four sphere wheels of 0.27 m on hinges (0.6 kg m^2), and the rear wheels driven
by the induction motor's line at pedal 0.7 through the gearbox (T = T0 (1 - k2 G w)).
The road is a MuJoCo height field of the undulating profile at the terrain's 0.25 m
cells. The car's body does not collide (gradbed's collision box is gated off too).

The drive runs inside MuJoCo's C rollout (`mujoco.rollout`, one thread), so Python costs
nothing per step. Prints the real-time factor of the rollout alone and of the whole
(model compiled, state set, rollout), as JSON, and the car's final speed and station as
a check that it drove the road.

    pip install mujoco==4.0.0
    python3 benches/mujoco_sphere_wheels.py [--duration 60] [--repeats 3]

docs/performance.md gives the figures.
"""

import argparse
import json
import math
import time

import numpy as np

# The e2o (vehicles/e2o.toml).
MASS_KG = 1250.0
INERTIA_KGM2 = (400.0, 1100.0, 1150.0)
WHEELBASE_M = 1.958
TRACK_M = 1.30
FRONT_LOAD_FRACTION = 0.45
WHEEL_RADIUS_M = 0.27
WHEEL_INERTIA_KGM2 = 0.6
WHEEL_MASS_KG = 15.0
SPRING_NPM = 24000.0
DAMPER_NSPM = 1600.0
FREE_LENGTH_M = 0.25
# Pedal 0.7 of the induction motor: k1 (0.7 Ep_max)^2 at stall, through the gear and
# the driveline's efficiency, split over the two rear wheels; its speed slope k2.
K1, K2, EP_MAX_V, GEAR, EFFICIENCY = 0.06692, 0.00126, 37.0, 10.23, 0.85
WHEEL_STALL_NM = K1 * (0.7 * EP_MAX_V) ** 2 * GEAR * EFFICIENCY / 2.0
WHEEL_SLOPE_NMSPR = -WHEEL_STALL_NM * K2 * GEAR

# terrains/undulating.toml.
SINES = ((0.80, 110.0, 0.0), (0.176, 47.0, 1.1), (0.04, 23.0, 2.3))
CELL_M = 0.25
ROAD_HALF_WIDTH_M = 4.0
START_STATION_M = -20.0
ROAD_LENGTH_M = 1000.0  # past the 60 s drive's 773 m
HFIELD_BASE_M = 1.0  # the height field's solid depth below its lowest point
SPAWN_DROP_M = 0.6  # the chassis starts this far above its wheels' touching height


def height_m(x_m):
    return sum(a * math.sin(2.0 * math.pi * x_m / w + p) for a, w, p in SINES)


def model_xml(road_length_m):
    ncol = int(round(road_length_m / CELL_M)) + 1
    nrow = int(round(2.0 * ROAD_HALF_WIDTH_M / CELL_M)) + 1
    x0 = START_STATION_M
    xs = [x0 + CELL_M * j for j in range(ncol)]
    profile = np.array([height_m(x) for x in xs])
    lo, hi = profile.min(), profile.max()
    normalized = (profile - lo) / (hi - lo)
    elevation = " ".join(f"{v:.9f}" for v in np.tile(normalized, nrow))
    half_x = 0.5 * road_length_m
    centre_x = x0 + half_x
    spawn_z = height_m(0.0) - lo + WHEEL_RADIUS_M + SPAWN_DROP_M
    corners = []
    for name, x, y in (
        ("fl", WHEELBASE_M * (1 - FRONT_LOAD_FRACTION), 0.5 * TRACK_M),
        ("fr", WHEELBASE_M * (1 - FRONT_LOAD_FRACTION), -0.5 * TRACK_M),
        ("rl", -WHEELBASE_M * FRONT_LOAD_FRACTION, 0.5 * TRACK_M),
        ("rr", -WHEELBASE_M * FRONT_LOAD_FRACTION, -0.5 * TRACK_M),
    ):
        corners.append(
            f"""
      <body name="strut_{name}" pos="{x} {y} 0">
        <joint name="susp_{name}" type="slide" axis="0 0 1" range="{-FREE_LENGTH_M} 0"
               limited="true" stiffness="{SPRING_NPM}" damping="{DAMPER_NSPM}"
               springref="0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <body name="wheel_{name}" pos="0 0 0">
          <joint name="spin_{name}" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="{WHEEL_MASS_KG}"
                    diaginertia="{0.5 * WHEEL_INERTIA_KGM2} {WHEEL_INERTIA_KGM2} {0.5 * WHEEL_INERTIA_KGM2}"/>
          <geom type="sphere" size="{WHEEL_RADIUS_M}" contype="1" conaffinity="0"/>
        </body>
      </body>"""
        )
    motors = "".join(
        f"""
    <general joint="spin_{n}" gainprm="{WHEEL_STALL_NM}" biastype="affine"
             biasprm="0 0 {WHEEL_SLOPE_NMSPR}" ctrlrange="0 1"/>"""
        for n in ("rl", "rr")
    )
    return f"""
<mujoco model="e2o-sphere-wheels">
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <asset>
    <hfield name="road" nrow="{nrow}" ncol="{ncol}"
            size="{half_x} {ROAD_HALF_WIDTH_M} {hi - lo} {HFIELD_BASE_M}" elevation="{elevation}"/>
  </asset>
  <worldbody>
    <geom type="hfield" hfield="road" pos="{centre_x} 0 0" contype="0" conaffinity="1"/>
    <body name="chassis" pos="0 0 {spawn_z}">
      <freejoint/>
      <inertial pos="0 0 0" mass="{MASS_KG - 4 * (WHEEL_MASS_KG + 1)}"
                diaginertia="{INERTIA_KGM2[0]} {INERTIA_KGM2[1]} {INERTIA_KGM2[2]}"/>
      <geom type="box" size="1.64 0.757 0.2" contype="0" conaffinity="0" mass="0"/>
      {"".join(corners)}
    </body>
  </worldbody>
  <actuator>{motors}
  </actuator>
</mujoco>"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs")
    args = parser.parse_args()

    import mujoco
    from mujoco import rollout

    nstep = int(round(args.duration / 0.001))
    results = []
    for _ in range(args.repeats):
        wall = time.perf_counter()
        model = mujoco.MjModel.from_xml_string(model_xml(ROAD_LENGTH_M))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state0, spec)
        control = np.ones((1, nstep, model.nu))
        setup_s = time.perf_counter() - wall
        t0 = time.perf_counter()
        states, _ = rollout.rollout(model, data, state0[None, :], control)
        rollout_s = time.perf_counter() - t0
        total_s = time.perf_counter() - wall
        # Full physics state: time, qpos (chassis x first), qvel (chassis vx first), ...
        final = states[0, -1]
        x_m = final[1]
        vx_mps = final[1 + model.nq]
        results.append(
            {
                "rollout_s": rollout_s,
                "setup_s": setup_s,
                "real_time_factor_rollout": args.duration / rollout_s,
                "real_time_factor_total": args.duration / total_s,
                "final_x_m": x_m,
                "final_speed_mps": vx_mps,
            }
        )
    factors = sorted(r["real_time_factor_rollout"] for r in results)
    print(
        json.dumps(
            {
                "mujoco": mujoco.__version__,
                "duration_s": args.duration,
                "steps": nstep,
                "median_real_time_factor_rollout": factors[len(factors) // 2],
                "runs": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
