"""One reader of saved designs (homatt.load_design): every kind round-trips, flies through the
doors with the controller its guarantee is for, and files of 0.3.0 still load."""

import json
import math
import warnings

import numpy as np
import pytest

import homatt
from homatt.cli import main
from homatt.controllers import FixedTimeController, HomogeneousController
from homatt.controllers.integral import HomogeneousIntegralController
from homatt.errors import FileFormatError
from homatt.loop.trajectories import ConstantAttitude, EigenaxisSlew
from homatt.scenario import ScenarioError, load_scenario, run_scenario
from homatt.so3 import exp, log, rotation_angle
from homatt.studies.saved_designs import SavedIntegralDesign, flown_controller, load_design, saved_tracker
from homatt.studies.slew_plan import PlannedSlew

#: a body with products of inertia (kg m^2), 9 numbers as the CLI takes them
J9 = "0.05,0.002,0,0.002,0.07,0.001,0,0.001,0.09"
J = np.array([[0.05, 0.002, 0.0], [0.002, 0.07, 0.001], [0.0, 0.001, 0.09]])


def _state(seed=3):
    rng = np.random.default_rng(seed)
    return exp(rng.normal(size=3) * 0.4), rng.normal(size=3) * 0.05


def _same_torque(tracker, controller, inertia, limit, reference):
    R, w = _state()
    direct = homatt.AttitudeTracker(controller, inertia, reference, limit)
    np.testing.assert_array_equal(tracker(0.3, R, w), direct(0.3, R, w))


@pytest.mark.parametrize("fixed_time", [False, True])
def test_a_vehicle_design_round_trips_and_flies_as_saved(tmp_path, capsys, fixed_time):
    path = tmp_path / "d.json"
    assert main(["design", "--inertia", J9, "--torque-limit", "0.02", "--max-angle", "60", "--save", str(path),
                 "--check", "8", "--adversary", "0"] + (["--fixed-time"] if fixed_time else [])) == 0
    capsys.readouterr()
    saved = load_design(path, certify=True)  # the certificate recomputed: the same file again
    assert isinstance(saved, homatt.VehicleDesign) and saved.fixed_time == fixed_time and saved.certified
    np.testing.assert_array_equal(saved.specs.inertia, J)
    again = tmp_path / "again.json"
    saved.save(again)
    assert json.loads(again.read_text()) == json.loads(path.read_text())
    ctl = flown_controller(saved)
    assert isinstance(ctl, FixedTimeController if fixed_time else HomogeneousController)
    _same_torque(saved_tracker(saved), ctl, J, saved.specs.torque_limit, ConstantAttitude())


def test_a_planned_slew_round_trips_and_flies_its_profile_to_the_target(tmp_path, capsys):
    path = tmp_path / "slew.json"
    assert main(["design", "--inertia", J9, "--torque-limit", "0.02", "--max-angle", "60", "--objective", "slew",
                 "--slew-axis", "1,2,3", "--control-period", "0.01", "--save", str(path)]) == 0
    capsys.readouterr()
    plan = load_design(path, certify=True)
    assert isinstance(plan, PlannedSlew) and isinstance(plan.reference, EigenaxisSlew)
    assert plan.reference.angle == pytest.approx(math.radians(60), rel=1e-12)
    again = tmp_path / "again.json"
    plan.save(again)
    assert json.loads(again.read_text()) == json.loads(path.read_text())
    tracker = saved_tracker(plan)
    assert tracker.reference is plan.reference
    with pytest.raises(ValueError, match="flies its own profile"):
        saved_tracker(plan, reference=ConstantAttitude())
    # a tampered profile (another angle than its start and target give) is refused
    data = json.loads(path.read_text())
    data["slew"]["angle"] *= 1.01
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="angle"):
        load_design(tmp_path / "bad.json")
    # the scenario door: the plan from its own start, on the target within 0.01 deg at the end
    toml = (f't_final = {math.ceil(plan.completion_bound * 2)}\ndt = 0.0025\ncontrol_period = 0.01\n'
            f'torque_limit = 0.02\n[plant]\ninertia = {J.tolist()}\n[controller]\ndesign = "{path}"\n')
    (tmp_path / "s.toml").write_text(toml)
    summary = run_scenario(tmp_path / "s.toml", out=tmp_path / "out")
    res = homatt.SimulationResult.load(next((tmp_path / "out").rglob("*.npz")))
    assert np.degrees(np.linalg.norm(res.theta_e[-1])) < 0.01
    assert np.degrees(float(rotation_angle(log(res.R[-1] @ plan.reference.R_target.T)))) < 0.01
    # the run names the plan's completion bound, not the tracking design's settling bound, and says
    # it is the continuous-time loop's: the held feed-forward's jump at the profile's end re-settles
    # the sampled loop after it (here 5.27 s against 4.19 s), so it is not judged as broken
    run = summary["runs"][0]
    assert run["convergence_bound_s"] == pytest.approx(plan.completion_bound, rel=1e-12)
    assert not run["bound_applies"] and run["bound_respected"] is None
    assert "completion bound is the continuous-time loop's" in run["bound_note"]
    # a scenario whose start or target disagrees with the plan is told so
    (tmp_path / "start.toml").write_text(toml + "[initial]\nrotation_vector = [1.0, 0.0, 0.0]\n")
    with pytest.raises(ScenarioError, match=r"\[initial\]: the slew plan"):
        load_scenario(tmp_path / "start.toml")
    (tmp_path / "target.toml").write_text(toml + "[reference]\nrotation_vector = [0.0, 0.5, 0.0]\n")
    with pytest.raises(ScenarioError, match=r"\[reference\]: the slew plan"):
        load_scenario(tmp_path / "target.toml")
    # verify --design samples the tracking set around the profile and checks the tracking bound
    assert main(["verify", "--design", str(path), "--samples", "16", "--chunk-size", "16", "--workers", "1",
                 "--quiet", "--out", str(tmp_path / "v")]) == 0
    # the C library flies the plan too: its profile (homatt_slew_reference) and the tracking torque,
    # checked by make test against homatt's along the slew; a plan from a start rate as well
    import shutil
    import subprocess
    plans = [path]
    assert main(["design", "--inertia", J9, "--torque-limit", "0.02", "--max-angle", "60", "--objective", "slew",
                 "--slew-axis", "0,1,0", "--start-rate", "-0.05", "--control-period", "0.01",
                 "--save", str(tmp_path / "turning.json")]) == 0
    plans.append(tmp_path / "turning.json")
    for k, plan_path in enumerate(plans):
        out = tmp_path / f"c{k}"
        assert main(["export-c", "--design", str(plan_path), "--out", str(out)]) == 0
        assert "HOMATT_SLEW_PLAN" in (out / "homatt_params.h").read_text()
        assert "homatt_slew_reference" in (out / "README.md").read_text()
        if shutil.which("make") and shutil.which("cc"):
            proc = subprocess.run(["make", "-C", str(out), "test"], capture_output=True, text=True)
            assert proc.returncode == 0 and " 0 failed" in proc.stdout, proc.stdout + proc.stderr
    capsys.readouterr()
    assert main(["export-c", "--design", str(path), "--inertia", "1,2,3", "--out", str(tmp_path / "x")]) == 2
    assert "planned slew with its own body" in capsys.readouterr().err


def test_an_integral_design_round_trips_with_its_vehicle_and_flies_at_its_period(tmp_path, capsys):
    pytest.importorskip("cvxpy")
    path = tmp_path / "pi.json"
    assert main(["design", "--integral", "--from-pid", "2.38,1.403,2.357", "--mu", "-1/3", "--control-period", "0.01",
                 "--inertia", J9, "--torque-limit", "0.02", "--save", str(path)]) == 0
    capsys.readouterr()
    saved = load_design(path)
    assert isinstance(saved, SavedIntegralDesign) and saved.control_period == 0.01
    np.testing.assert_array_equal(saved.inertia, J)
    np.testing.assert_array_equal(saved.torque_limit, [0.02] * 3)
    again = tmp_path / "again.json"
    saved.save(again)
    assert load_design(again).file_dict() == saved.file_dict()
    ctl = flown_controller(saved)
    assert isinstance(ctl, HomogeneousIntegralController) and ctl.control_period == 0.01
    with pytest.raises(ValueError, match="control period of 0.01 s, not 0.02 s"):
        flown_controller(saved, 0.02)
    _same_torque(saved_tracker(saved), ctl, J, saved.torque_limit, ConstantAttitude())
    # the C library from the same file takes the vehicle from it
    assert main(["export-c", "--design", str(path), "--out", str(tmp_path / "c")]) == 0
    params = (tmp_path / "c" / "homatt_params.h").read_text()
    assert "0.002" in params and "0.07" in params
    # verify --design has no bound to check for it, and says what checks it
    assert main(["verify", "--design", str(path), "--samples", "4", "--quiet", "--out", str(tmp_path / "v")]) == 2
    assert "no settling bound" in capsys.readouterr().err


def test_an_integral_file_of_0_3_0_loads_with_a_future_warning(tmp_path):
    """0.3.0 wrote ``"type": "u_hom_pi"`` and no ``"kind"``, no vehicle."""
    pytest.importorskip("cvxpy")
    design = homatt.design.integral.design_integral(-1 / 3, 1.403, 2.38, 2.357)
    old = {"type": "u_hom_pi", "design": design.summary(), "control_period": 0.01, "verified": None,
           "certificate": None}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    with pytest.warns(FutureWarning, match="0.3.0"):
        saved = load_design(path)
    assert isinstance(saved, SavedIntegralDesign) and saved.inertia is None
    with pytest.raises(ValueError, match="give the vehicle's inertia"):
        saved_tracker(saved)
    saved_tracker(saved, inertia=J)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        saved.save(tmp_path / "new.json")
        load_design(tmp_path / "new.json")


@pytest.mark.parametrize("content, message", [
    ("[1, 2]", "a JSON object expected"),
    ('{"kind": "u_2"}', "its 'kind' must be"),
    ('{"kind": "u_hom_pi", "design": {}, "control_period": 0.01}', "missing mu"),
    ('{"kind": "u_hom"}', "not a homatt design"),
])
def test_a_file_that_is_no_design_is_a_file_format_error_naming_it(tmp_path, content, message):
    path = tmp_path / "x.json"
    path.write_text(content)
    with pytest.raises(FileFormatError, match=message) as info:
        load_design(path)
    assert "x.json" in str(info.value)


def test_tampered_files_are_refused_naming_what_is_wrong(tmp_path, capsys):
    """A NaN bound, a NaN or out-of-range slew number, a slew section that is no object, a share that
    does not give the profile's acceleration, a sampled peak above the limit, a missing key: each a
    FileFormatError naming it (and exit 2 from the commands); saved_tracker of a path says to load it;
    export-c of a design whose practical guarantee is for the implicit law refuses to export the held one."""
    plan = tmp_path / "slew.json"
    assert main(["design", "--inertia", J9, "--torque-limit", "0.02", "--max-angle", "60", "--objective", "slew",
                 "--slew-axis", "1,2,3", "--control-period", "0.01", "--save", str(plan)]) == 0
    capsys.readouterr()
    good = json.loads(plan.read_text())

    def bad(edit, message):
        data = json.loads(json.dumps(good))
        edit(data)
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(data))
        with pytest.raises(FileFormatError, match=message):
            load_design(path)
        assert main(["export-c", "--design", str(path), "--out", str(tmp_path / "c")]) == 2
        capsys.readouterr()

    bad(lambda d: d.update(settling_time_bound=float("nan")), "must be finite")
    bad(lambda d: d["slew"].update(angle=float("nan")), "not finite")
    bad(lambda d: d.update(slew="x"), "'slew' section must be an object")
    bad(lambda d: d["slew"].update(share=1.5), "share 1.5")
    bad(lambda d: d["slew"].update(sampled_peak=[1.0, 1.0, 1.0]), "exceeds its torque limit")
    bad(lambda d: d["slew"].pop("angle"), "missing 'angle'")
    bad(lambda d: d.update(specs=None), "'specs' must be an object")
    with pytest.raises(TypeError, match="load_design"):
        saved_tracker(str(plan))
    implicit = tmp_path / "implicit.json"
    assert main(["design", "--inertia", "0.02,0.03,0.04", "--torque-limit", "0.05", "--max-angle", "90",
                 "--digital-law", "implicit", "--control-period", "0.02", "--check", "8", "--adversary", "0",
                 "--save", str(implicit)]) == 0
    capsys.readouterr()
    assert main(["export-c", "--design", str(implicit), "--out", str(tmp_path / "ci")]) == 2
    assert "implicit digital law" in capsys.readouterr().err
