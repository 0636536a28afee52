"""``homatt simulate SCENARIO.toml``: the template is the paper's Case 1, every way of giving an
attitude agrees, and a bad key or value gets one line naming it."""

import json
import re

import numpy as np
import pytest

import homatt
from homatt.cli import main
from homatt.experiments import constants as C
from homatt.scenario import TEMPLATE, ScenarioError, load_scenario, run_scenario, scenario_summary_lines
from homatt.scenario.parse import _unknown_keys


def _short(text: str, t_final: float = 3.0) -> str:
    return text.replace("t_final = 10.0", f"t_final = {t_final}")


def test_template_is_the_papers_case1(tmp_path):
    summary = run_scenario(_short(TEMPLATE), out=tmp_path)
    ref = homatt.simulate(homatt.HomogeneousController(homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)),
                          C.INERTIA, homatt.paper_reference(horizon=4.0), C.R0, C.OMEGA0, 3.0, torque_limit=0.5)
    run = summary["runs"][0]
    assert run["energy_0_to_4"] == pytest.approx(ref.control_energy(3.0), rel=1e-9)
    assert run["settling_time"]["0.001"] == pytest.approx(1.914, abs=1e-9)
    assert run["settling_time"]["0.001"] == ref.settling_time(1e-3)
    assert run["saturation_active"] is False and run["bound_applies"] is True
    assert run["jumps"] == pytest.approx([j.time for j in ref.jumps]) == [0.044]
    assert run["bound_respected"] is True and run["convergence_bound_s"] == pytest.approx(9.8244, abs=1e-3)
    for name in ("seed0.npz", "seed0.csv", "seed0.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    loaded = homatt.SimulationResult.load(tmp_path / "seed0.npz")
    # the template prints the inertia's moments as decimals (0.0082 is not 1e-2 * 0.82 in binary),
    # so the two runs part at rounding level, which the 1e-7 sampling floor amplifies to 1e-7 relative
    assert np.allclose(loaded.xi_norm, ref.xi_norm, rtol=1e-6)
    csv = np.genfromtxt(tmp_path / "seed0.csv", delimiter=",", names=True)
    assert np.array_equal(csv["xi_norm"], loaded.xi_norm) and np.array_equal(csv["time"], loaded.time)
    assert json.loads((tmp_path / "summary.json").read_text())["controller"] == "u_hom"


def test_attitude_forms_agree():
    R = homatt.so3.exp([0.3, -0.2, 0.9])
    q = homatt.so3.matrix_to_quaternion(R, scalar_first=True)
    base = "t_final = 1.0\n[initial]\n"
    forms = [f"rotation_vector = {[0.3, -0.2, 0.9]}", f"quaternion = {q.tolist()}", f"matrix = {R.tolist()}"]
    for form in forms:
        assert np.allclose(load_scenario(base + form)["R0"], R, atol=1e-12)


def test_every_controller_and_perturbation_loads(tmp_path):
    text = _short(TEMPLATE, 0.5).replace("factor = 0.0", "factor = 1.0").replace("random_torque = 0.0",
                                                                              "random_torque = 0.01")
    text = text.replace("attitude = 0.0", "attitude = 0.01").replace("rate = 0.0 ", "rate = 0.01 ")
    scn = load_scenario(text)
    assert scn["options"]["noise"] is not None and len(scn["options"]["perturbation"]) == 2
    for ctl in ('type = "u_2"\nkp = 12.0\nkd = 6.0', 'type = "u_1"\nalpha = 0.5', 'type = "u_fxt"\nmu = "-1/3"'):
        s = "t_final = 0.5\n[controller]\n" + ctl
        summary = run_scenario(s, out=tmp_path / ctl.split('"')[1])
        assert np.isfinite(summary["runs"][0]["final_xi_norm"])


@pytest.mark.parametrize("text, key", [
    ("t_final = 1\nt_finl = 2", "t_finl"),
    ("t_final = 1\n[plant]\ninertai = [1, 1, 1]", "plant.inertai"),
    ("t_final = 1\n[plant]\ninertia = [1, -1, 1]", "plant.inertia"),
    ("t_final = -1", "t_final"),
    ("dt = 0.001", "t_final"),
    ("t_final = 1\n[controller]\ntype = \"u_9\"", "controller.type"),
    ("t_final = 1\n[controller]\ntype = \"u_2\"\nmu = 0", "controller.mu"),
    ("t_final = 1\n[controller]\nmu = \"one third\"", "controller.mu"),
    ("t_final = 1\n[initial]\nquaternion = [1, 1, 0, 0]", "initial.quaternion"),
    ("t_final = 1\n[initial]\nmatrix = [[2, 0, 0], [0, 1, 0], [0, 0, 1]]", "initial.matrix"),
    ("t_final = 1\n[reference]\ntype = \"polynomial_rate\"", "reference.omega_coefficients"),
    ("t_final = 1\nseeds = [-1]", "seeds"),
    ("t_final = 1\n[noise]\nrate = -0.1", "noise"),
    ("t_final = 1\n[perturbation]\nmode = \"jerk\"", "perturbation.mode"),
    ("t_final = 1\nplant = 3", "plant"),
    ("t_final = [", "TOML"),
])
def test_bad_scenarios_name_the_key(text, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.").replace("[", r"\[")):
        load_scenario(text)


def test_cli(tmp_path, capsys):
    assert main(["simulate", "--template"]) == 0
    assert capsys.readouterr().out == TEMPLATE
    path = tmp_path / "s.toml"
    path.write_text("t_final = 1\n[plant]\ninertai = [1, 1, 1]\n")
    assert main(["simulate", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "plant.inertai" in err[0]
    path.write_text(_short(TEMPLATE, 2.5))
    assert main(["simulate", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "|xi| stays < 1e-3 from 1.914 s" in out and (tmp_path / "o" / "scenario.toml").exists()


def test_design_from_specs_scenario_and_honest_bound(tmp_path):
    """[controller] design = "specs": certified gains for the scenario's plant and limit; the loop
    stays within the limit (no saturation), so the printed bound applies; a limit below what the
    paper's gains need saturates and the summary says the bound does not apply."""
    text = _short(TEMPLATE, 12.0).replace('type = "polynomial_rate"', 'type = "constant"')
    text = text.replace('omega_coefficients = [[0.0, 3.0, 0.0], [-0.2, -0.2, 1.0]]', '')
    specs = text.replace('type = "u_hom"', 'design = "specs"\nmax_angle = 180.0\nmax_rate = 1.0\ntype = "u_hom"')
    for key in ("K1", "k2", "epsilon"):  # mu = -1/3 stays: the search runs over one degree (CI time)
        specs = re.sub(rf"^{key} = ", f"# {key} = ", specs, flags=re.M)
    summary = run_scenario(specs, out=tmp_path / "specs")
    run = summary["runs"][0]
    assert run["saturation_active"] is False and run["bound_applies"] is True
    assert max(run["max_abs_torque"]) <= 0.5
    assert run["settling_time"]["1e-06"] is not None and run["settling_time"]["1e-06"] <= run["convergence_bound_s"]
    tight = text.replace("torque_limit = 0.5 ", "torque_limit = 0.05 ")
    run = run_scenario(tight, out=tmp_path / "tight")["runs"][0]
    assert run["saturation_active"] is True and run["bound_applies"] is False
    lines = scenario_summary_lines(run_scenario(tight, out=tmp_path / "tight2"), tmp_path)
    assert "not applicable: saturation was active" in lines[1]
    with pytest.raises(ScenarioError, match="controller.kp: not specs"):
        load_scenario(specs.replace('\ndesign = "specs"', '\ndesign = "specs"\nkp = 1.0'))
    with pytest.raises(ScenarioError, match="settling_time"):
        load_scenario(specs.replace("\nmax_rate = 1.0\n", "\nmax_rate = 1.0\nsettling_time = 0.01\n"))


def test_noisy_run_never_settles_and_says_so(tmp_path):
    noisy = _short(TEMPLATE, 3.0).replace("attitude = 0.0 ", "attitude = 0.05 ").replace("rate = 0.0 ", "rate = 0.05 ")
    summary = run_scenario(noisy, out=tmp_path)
    run = summary["runs"][0]
    assert run["settling_time"]["0.001"] is None and run["bound_applies"] is False
    line = scenario_summary_lines(summary, tmp_path)[1]
    assert "never (does not stay below)" in line and "at never" not in line and "measurement noise" in line


def test_template_comments_are_valid_toml_when_uncommented():
    """Every commented ``# key = value`` line of the template parses when uncommented alone."""
    import tomllib

    lines = TEMPLATE.splitlines()
    tried = 0
    for i, line in enumerate(lines):
        m = re.match(r"^# ([A-Za-z_0-9]+) = ", line)
        if not m:
            continue
        trial = lines[:i] + [line[2:]] + lines[i + 1:]
        data = tomllib.loads("\n".join(trial))  # raises on invalid TOML
        sections = [ln.strip("[] ").split("]")[0] for ln in lines[:i] if ln.startswith("[")]
        table = data[sections[-1]] if sections else data  # before any section: a top-level key
        assert m.group(1) in table, (sections[-1:], line)
        assert not _unknown_keys(data), (line, _unknown_keys(data))  # a key the schema knows
        tried += 1
    assert tried >= 9


def test_all_unknown_keys_reported_at_once(tmp_path):
    text = _short(TEMPLATE).replace('type = "u_hom" ', 'type = "u_2"    ').replace("t_final = 3.0", "t_final = 3.0\nspeed = 1")
    text = text.replace("[noise]", "[noise]\ncolour = 1")
    with pytest.raises(ScenarioError) as err:
        load_scenario(text)
    assert "'speed'" in str(err.value) and "'noise.colour'" in str(err.value)
    with pytest.raises(ScenarioError) as err:
        load_scenario(_short(TEMPLATE).replace('type = "u_hom" ', 'type = "u_2"    '))
    assert all(f"controller.{k}" in str(err.value) for k in ("K1", "epsilon", "k2", "mu"))
    # a failing run leaves no folder behind
    out = tmp_path / "never"
    bad = _short(TEMPLATE).replace("omega = [0.0, -1.0, 0.0]", "omega = [0.0, -1e6, 0.0]")
    with pytest.raises(Exception):
        run_scenario(bad, out=out)
    assert not out.exists()


def test_load_scenario_gives_a_frozen_typed_scenario():
    import dataclasses

    from homatt.scenario import Scenario

    scn = load_scenario(_short(TEMPLATE))
    assert isinstance(scn, Scenario)
    assert scn["t_final"] == scn.t_final and scn.controller.name == "u_hom"
    with pytest.raises(dataclasses.FrozenInstanceError):
        scn.t_final = 1.0
