"""The Python package against the CLI: the same run, the same bytes; Python controllers;
errors with the CLI's messages."""

import json
import os
import pathlib
import re
import subprocess
import time

import numpy as np
import pytest

import gradbed

REPO = pathlib.Path(__file__).resolve().parents[2]
GRADBED = os.environ.get("GRADBED_BIN", str(REPO / "target" / "release" / "gradbed"))


def cli(*args, cwd=REPO):
    return subprocess.run([GRADBED, *args], cwd=cwd, capture_output=True, text=True)


class PI:
    """A plain PI speed controller on the measured speed, tracking the plan's reference."""

    name = "py-pi"

    def __init__(self, kp=0.25, ki=0.05):
        self.kp, self.ki = kp, ki
        self.reset()

    def reset(self):
        self.integral = 0.0
        self.reference_mps = 0.0

    def on_plan(self, plan, measurements):
        self.reference_mps = plan["target_mps"]

    def step(self, m, dt_s):
        error = self.reference_mps - m["speed_mps"]
        self.integral = min(max(self.integral + error * dt_s, -20.0), 20.0)
        u = self.kp * error + self.ki * self.integral
        return (min(u, 1.0), 0.0) if u >= 0 else (0.0, min(-u, 1.0))


@pytest.mark.skipif(not os.path.exists(GRADBED), reason="needs the gradbed binary (cargo build --release)")
def test_a_builtin_controller_gives_the_clis_trace_bit_for_bit(tmp_path):
    """The same inputs give a byte-identical trace CSV and the same summary through
    Python and through `gradbed run`."""
    py_csv, cli_csv, cli_json = tmp_path / "py.csv", tmp_path / "cli.csv", tmp_path / "cli.json"
    result = gradbed.Experiment(data_dir=REPO).run("ga-sdc", csv=py_csv)
    out = cli("run", "--controller", "ga-sdc", "--no-record", "--csv", str(cli_csv), "--json", str(cli_json))
    assert out.returncode == 0, out.stderr
    assert py_csv.read_bytes() == cli_csv.read_bytes()
    import json

    cli_summary = json.loads(cli_json.read_text())
    for key in ("rms_error_kmh", "steady_state_error_kmh", "rise_time_s", "overshoot_pct", "energy_wh"):
        assert result.summary["metrics"][key] == cli_summary["metrics"][key], key
    # The in-memory trace is the CSV's: same columns, same rows.
    header = cli_csv.read_text().splitlines()[0].split(",")
    assert list(result.trace) == header
    rows = len(cli_csv.read_text().splitlines()) - 1
    assert result.trace["v_mps"].shape == (rows,)
    assert result.trace["mode"].dtype.kind == "U"


def test_a_python_controller_tracks_the_set_point():
    """A pure-Python PI controller drives the paper's set-point run (20 s, undulating
    road) to within 5 km/h RMS with no physics failure; its real-time factor is printed."""
    exp = gradbed.Experiment(data_dir=REPO)
    start = time.perf_counter()
    result = exp.run(PI())
    wall_s = time.perf_counter() - start
    assert result.error is None, result.error
    rms = result.summary["metrics"]["rms_error_kmh"]
    print(f"python PI: RMS {rms:.3f} km/h, {20.0 / wall_s:.0f}x real time")
    assert rms < 5.0
    assert result.summary["controller"] == "py-pi"
    assert abs(result.trace["t_s"][-1] - 20.0) < 1e-9
    # Reproducible: the same run again gives the same trace.
    again = exp.run(PI())
    assert np.array_equal(again.trace["v_mps"], result.trace["v_mps"])


def test_a_controller_that_raises_stops_the_run_and_raises():
    """An exception in step() stops the run and reaches the caller unchanged."""

    class Broken(PI):
        def step(self, m, dt_s):
            if m["t_s"] > 1.0:
                raise RuntimeError("broken at one second")
            return super().step(m, dt_s)

    with pytest.raises(RuntimeError, match="broken at one second"):
        gradbed.Experiment(data_dir=REPO).run(Broken())


def test_an_out_of_range_answer_is_refused():
    """A pedal outside [0, 1] (or NaN) stops the run with a GradbedError naming the time
    and the allowed range."""

    class Wild:
        def step(self, m, dt_s):
            return (1.5, 0.0)

    with pytest.raises(gradbed.GradbedError, match=r"pedal 1.5, brake 0: each must be a travel fraction in \[0, 1\]"):
        gradbed.Experiment(data_dir=REPO).run(Wild())

    class Nan:
        def step(self, m, dt_s):
            return (float("nan"), 0.0)

    with pytest.raises(gradbed.GradbedError, match="travel fraction"):
        gradbed.Experiment(data_dir=REPO).run(Nan())


@pytest.mark.skipif(not os.path.exists(GRADBED), reason="needs the gradbed binary (cargo build --release)")
def test_bad_input_raises_the_clis_message(tmp_path):
    """A vehicle file with a value out of range raises GradbedError with exactly the
    message the CLI prints (file, key, allowed range)."""
    text = (REPO / "vehicles" / "e2o.toml").read_text()
    assert "mass_kg = 1220" in text or "mass_kg" in text
    bad = tmp_path / "heavy.toml"
    lines = []
    for line in text.splitlines():
        if line.strip().startswith("mass_kg"):
            line = "mass_kg = -5.0"
        lines.append(line)
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(gradbed.GradbedError) as raised:
        gradbed.Experiment(vehicle=str(bad), data_dir=REPO)
    out = cli("run", "--vehicle", str(bad), "--no-record")
    assert out.returncode == 2
    assert str(raised.value) == out.stderr.strip().removeprefix("error: ")
    assert str(bad) in str(raised.value) and "mass_kg" in str(raised.value)
    with pytest.raises(gradbed.GradbedError, match="no-such-controller"):
        gradbed.Experiment(data_dir=REPO).run("no-such-controller")


def test_a_bad_seed_raises_gradbed_error_naming_its_range():
    """A negative, too large or non-integer seed raises GradbedError
    naming the value and the range (not OverflowError or TypeError); the largest seed
    runs."""
    for seed, said in [(-1, "seed = -1: out of range"), (2**64, f"seed = {2**64}: out of range"),
                       (1.5, "seed = 1.5: must be an integer"), (True, "seed = True: must be an integer")]:
        with pytest.raises(gradbed.GradbedError, match=f"^{re.escape(said)}.*\\[0, 18446744073709551615\\]"):
            gradbed.Experiment(seed=seed, data_dir=REPO)
    assert gradbed.Experiment(seed=np.uint64(2**64 - 1), duration_s=0.1, data_dir=REPO).run("pid") is not None


def test_outputs_and_pandas(tmp_path):
    """csv= and record= write their files; to_pandas gives the trace's columns."""
    rrd = tmp_path / "run.rrd"
    result = gradbed.Experiment(data_dir=REPO, scenario="stop-and-go").run("pid", csv=tmp_path / "t.csv", record=rrd)
    assert rrd.stat().st_size > 10_000
    assert (tmp_path / "t.csv").read_text().startswith("t_s,")
    pd = pytest.importorskip("pandas")
    frame = result.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == list(result.trace)


def test_a_sweep_with_a_python_controller(tmp_path, monkeypatch):
    """gradbed.stress runs a sweep whose controller axis names a Python controller
    (a factory: the class), two jobs in parallel: one whole line per run, each
    recorded, and a controller that raises fails its own runs (their records name the
    exception) while the sweep finishes."""
    monkeypatch.setenv("GRADBED_DATA_DIR", str(REPO))

    class Flaky(PI):
        name = "flaky"

        def step(self, m, dt_s):
            if m["t_s"] > 2.0:
                raise ZeroDivisionError("flaky at two seconds")
            return super().step(m, dt_s)

    sweep = tmp_path / "py.toml"
    sweep.write_text(
        'description = "a Python controller"\nseed = 3\nsamples = 1\nfailure_rms_error_kmh = 8.0\n'
        '[axes]\nscenario = ["set-point"]\ncontroller = ["py-pi", "flaky"]\n'
        "grade_amplitude_pct = [0.0, 4.0]\n"
    )
    out = tmp_path / "py.jsonl"
    code = gradbed.stress(sweep, out, controllers={"py-pi": PI, "flaky": Flaky}, jobs=2)
    import json

    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == 4, lines
    text = out.read_text()
    assert text.count('"py-pi"') >= 2 and text.count('"flaky"') >= 2
    assert "ZeroDivisionError: flaky at two seconds" in text
    assert code == 0  # no threshold breached: the sweep file sets none
    for line in lines:
        failed = "ZeroDivisionError" in json.dumps(line)
        assert failed == ('"flaky"' in json.dumps(line)), line
    with pytest.raises(gradbed.GradbedError, match="not callable"):
        gradbed.stress(sweep, tmp_path / "x.jsonl", controllers={"py-pi": PI(), "flaky": Flaky})


def test_a_sweep_refuses_a_python_controller_its_axis_does_not_name(tmp_path, monkeypatch):
    """gradbed.stress with a controller the sweep's controller axis does not name
    (stress/ci.toml lists only built-ins) raises GradbedError naming it and the axis,
    before any run; the shipped example that names it runs it."""
    monkeypatch.setenv("GRADBED_DATA_DIR", str(REPO))
    out = tmp_path / "ci.jsonl"
    with pytest.raises(gradbed.GradbedError, match=r"axes.controller = .* does not name mine"):
        gradbed.stress(REPO / "stress" / "ci.toml", out, controllers={"mine": PI})
    assert not out.exists()
    example = tmp_path / "example.toml"
    text = (REPO / "stress" / "examples" / "python-controller.toml").read_text()
    # One grade and one mass error: the example's axes, cut to two runs.
    text = text.replace("[0.0, 4.0, 8.0]", "[4.0]").replace("[-20.0, 0.0, 20.0]", "[0.0]")
    example.write_text(text)
    code = gradbed.stress(example, out, controllers={"mine": PI}, jobs=2)
    lines = out.read_text().splitlines()
    assert len(lines) == 2 and sum('"mine"' in line for line in lines) == 1, lines
    assert code == 0


def test_a_controller_that_fails_as_it_is_made_prints_its_error_not_a_table(monkeypatch, capfd):
    """A Python controller whose constructor raises ends the run at once: `run` exits
    1 and prints the exception, with no table of n/a metrics."""

    class Broken(PI):
        def __init__(self):
            raise RuntimeError("no calibration file")

    monkeypatch.setenv("GRADBED_DATA_DIR", str(REPO))
    code = gradbed.cli(["run", "--controller", "broken", "--no-record"], controllers={"broken": Broken})
    out = capfd.readouterr().out
    assert code == 1, out
    assert "RuntimeError: no calibration file" in out, out
    assert "before anything could be measured" in out, out
    assert "rise time" not in out and "n/a" not in out, out


def test_a_curved_road_needs_a_path_follower():
    """On the curved hill a run with nothing steering is refused (GradbedError naming
    the flag); with Stanley it drives the curve within half a metre of the centre
    line and reports its lateral metrics."""
    with pytest.raises(gradbed.GradbedError, match="path_follower = none: road curved-hill bends"):
        gradbed.Experiment(data_dir=REPO, terrain="curved-hill", scenario="curve-cruise")
    with pytest.raises(gradbed.GradbedError, match="unknown path follower"):
        gradbed.Experiment(data_dir=REPO, terrain="curved-hill", scenario="curve-cruise", path_follower="autopilot")
    result = gradbed.Experiment(data_dir=REPO, terrain="curved-hill", scenario="curve-cruise", path_follower="stanley").run("ga-sdc")
    metrics = result.summary["metrics"]
    assert result.summary["error"] is None
    assert 0 < metrics["lateral_offset_max_m"] < 0.5, metrics
    assert metrics["lateral_accel_peak_mps2"] > 0.5, metrics


TOWN04 = REPO / "tests" / "data" / "third-party" / "opendrive" / "carla" / "Town04.xodr"


def test_an_opendrive_route_by_road_id_and_length(tmp_path):
    """``road_id`` and ``route_length_m`` pick a route of an OpenDRIVE map (as the CLI's
    --road-id and --route-length): Town04's road 45 and what follows it, driven with
    Stanley as the CLI drives it, the same summary; bad selections raise
    GradbedError with the key."""
    kwargs = dict(data_dir=REPO, terrain=str(TOWN04), scenario="cruise-60s", path_follower="stanley")
    result = gradbed.Experiment(road_id="45", route_length_m=1500.0, **kwargs).run("pid")
    assert result.summary["error"] is None, result.summary["error"]
    assert result.summary["metrics"]["lateral_offset_max_m"] < 0.2, result.summary["metrics"]
    out = cli("run", "--terrain", str(TOWN04), "--road-id", "45", "--route-length", "1500", "--scenario",
              "cruise-60s", "--path-follower", "stanley", "--controller", "pid", "--no-record", "--json", str(tmp_path / "s.json"))
    assert out.returncode == 0, out.stderr
    cli_metrics = json.loads((tmp_path / "s.json").read_text())["metrics"]
    assert cli_metrics["rms_error_kmh"] == result.summary["metrics"]["rms_error_kmh"]
    assert cli_metrics["lateral_offset_max_m"] == result.summary["metrics"]["lateral_offset_max_m"]
    with pytest.raises(gradbed.GradbedError, match="give one of them, not both"):
        gradbed.Experiment(route=["45", "46"], route_length_m=100.0, **kwargs)
    with pytest.raises(gradbed.GradbedError, match="a list of road ids"):
        gradbed.Experiment(route="45", **kwargs)
    with pytest.raises(gradbed.GradbedError, match=r"key `road_id` = \"3\".*\.xodr"):
        gradbed.Experiment(data_dir=REPO, terrain="slope-5pct", road_id="3")
    with pytest.raises(gradbed.GradbedError, match="route_length_m = -1"):
        gradbed.Experiment(route_length_m=-1.0, **kwargs)


def test_drive_cycle_with_air_density():
    """A shipped drive cycle runs from Python, with the energy and drive-quality
    summaries, and the air density reaches the drag (a denser air costs more aero work)."""
    thin = gradbed.Experiment(vehicle="leaf-2016", terrain="flat", scenario="hwfet", duration_s=120.0, air_density_kgpm3=1.0)
    thick = gradbed.Experiment(vehicle="leaf-2016", terrain="flat", scenario="hwfet", duration_s=120.0, air_density_kgpm3=1.2)
    a = thin.run("pid-ff").summary
    b = thick.run("pid-ff").summary
    assert a["air_density_kgpm3"] == 1.0 and b["air_density_kgpm3"] == 1.2
    assert b["energy"]["aero_mj"] > 1.15 * a["energy"]["aero_mj"]
    assert a["drive_quality"]["rmsse_kmh"] is not None
    assert a["energy"]["battery_wh_per_km"] > 0


def test_a_range_test_reports_its_range(tmp_path):
    """A range test (scenario range-udds: UDDS until the battery is empty) from Python:
    the Leaf from 1 % charge runs out within the first cycle, the run is no failure, and
    Result.range has the distance, the cycles and the battery's energy per km."""
    text = (REPO / "vehicles" / "leaf-2016.toml").read_text()
    assert "initial_soc = 0.9" in text
    low = tmp_path / "leaf-low.toml"
    low.write_text(text.replace("initial_soc = 0.9", "initial_soc = 0.01"))
    r = gradbed.Experiment(vehicle=str(low), scenario="range-udds", data_dir=REPO).run("ga-sdc")
    assert r.error is None, r.error
    assert r.range is not None and r.range["battery_empty"], r.range
    assert 0.5 < r.range["range_km"] < 5.0 and 0.0 < r.range["cycles"] < 1.0, r.range
    assert r.range == r.summary["range"]
    assert abs(r.range["range_km"] * r.range["battery_wh_per_km"] - r.range["battery_net_wh"]) < 1e-6 * r.range["battery_net_wh"]
    assert gradbed.Experiment(vehicle="leaf-2016", scenario="hwfet", data_dir=REPO, duration_s=5.0).run("pid-ff").range is None


def test_a_python_controller_sees_and_may_command_every_quantity_of_the_table():
    """The step's measurements hold every read quantity of the one table (the exec
    protocol's step keys), and every command of it is an answer: the pedals, an
    acceleration, a force, each with a steering angle; the pedals as a dict drive as the
    tuple does."""
    table = gradbed.quantities()
    reads = {q["key"] for q in table if q["direction"] == "read"}
    writes = [q["name"] for q in table if q["direction"] == "write"]
    assert {"speed_mps", "wheel_speeds_radps", "plan_elapsed_s", "roll_rad"} <= reads
    assert writes == ["pedal", "brake", "steer_rad", "accel_mps2", "force_n"]

    class Seer:
        def __init__(self, answer):
            self.answer, self.seen = answer, []

        def step(self, m, dt_s):
            self.seen.append(m)
            return self.answer

    answers = {
        "tuple": (0.3, 0.0),
        "pedals": {"pedal": 0.3, "brake": 0.0, "steer_rad": 0.0},
        "accel": {"accel_mps2": 0.5, "steer_rad": 0.0},
        "force": {"force_n": 800.0},
    }
    results = {}
    for kind, answer in answers.items():
        c = Seer(answer)
        results[kind] = gradbed.Experiment(data_dir=REPO, duration_s=2.0).run(c)
        assert results[kind].error is None, (kind, results[kind].error)
        assert reads <= set(c.seen[-1]), (kind, reads - set(c.seen[-1]))
        assert len(c.seen[-1]["wheel_speeds_radps"]) == 4
        assert c.seen[-1]["reference_mps"] is not None
    assert np.array_equal(results["tuple"].trace["v_mps"], results["pedals"].trace["v_mps"])
    # A requested acceleration drives the car forward.
    assert results["accel"].trace["v_mps"][-1] > results["accel"].trace["v_mps"][0]

    class Both:
        def step(self, m, dt_s):
            return {"pedal": 0.1, "brake": 0.0, "force_n": 10.0}

    with pytest.raises(gradbed.GradbedError, match="exactly one of the three"):
        gradbed.Experiment(data_dir=REPO, duration_s=1.0).run(Both())

    class Typo:
        def step(self, m, dt_s):
            return {"pedals": 0.1}

    with pytest.raises(gradbed.GradbedError, match='unknown key "pedals"'):
        gradbed.Experiment(data_dir=REPO, duration_s=1.0).run(Typo())
