"""One's own parts named by import path: ``[controller] type = "package.module:Name"`` with its
parameters and ``[disturbance] torque = "package.module:f"`` in a scenario, ``homatt verify
--controller package.module:Name``; bad paths give the one-line errors the built-in names give."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import homatt
from homatt.scenario import ScenarioError, load_scenario, run_scenario

MODULE = textwrap.dedent('''
    import numpy as np
    import homatt

    def pd(kp=12.0, kd=6.0):
        """A factory: the user's PD with its own gains."""
        return homatt.LinearPD(kp, kd)

    STIFF = homatt.LinearPD(20.0, 9.0)

    def push(t, R, w):
        return np.array([0.001, 0.0, 0.0])

    NOT_A_CONTROLLER = 3
''')

SCENARIO = '''
t_final = 0.5
[plant]
inertia = [0.01, 0.0082, 0.0148]
[initial]
rotation_vector = [0.3, -0.2, 0.1]
[controller]
type = "my_parts:pd"
kp = 8.0
kd = 4.0
[disturbance]
torque = "my_parts:push"
'''


@pytest.fixture()
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_parts.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("my_parts", None)
    return tmp_path


def test_scenario_runs_a_users_controller_and_torque(user_module, tmp_path):
    scn = load_scenario(SCENARIO)
    assert isinstance(scn["controller"], homatt.LinearPD)
    np.testing.assert_array_equal(scn["controller"].kp, 8.0 * np.eye(3))
    assert scn["options"]["disturbance"] is not None
    summary = run_scenario(SCENARIO, tmp_path / "out", progress=False)
    # the same loop run directly: the user's gains and torque reached the engine
    ref = homatt.ConstantAttitude(np.eye(3))
    direct = homatt.simulate(homatt.LinearPD(8.0, 4.0), np.diag([0.01, 0.0082, 0.0148]), ref,
                             homatt.so3.exp([0.3, -0.2, 0.1]), np.zeros(3), 0.5,
                             disturbances=homatt.TorqueDisturbance(lambda t, R, w: np.array([0.001, 0.0, 0.0])))
    saved = homatt.SimulationResult.load(tmp_path / "out" / "seed0.npz")
    np.testing.assert_array_equal(saved.omega, direct.omega)
    assert summary["runs"][0]["bound_applies"] is False  # u_2 promises no settling time


@pytest.mark.parametrize("text, words", [
    ('type = "my_parts:nope"', "has no 'nope'"),
    ('type = "no_such_module:pd"', "cannot import module 'no_such_module'"),
    ('type = "my_parts:NOT_A_CONTROLLER"', "neither a homatt Controller"),
    ('type = "my_parts:STIFF"\nkp = 1.0', "takes no parameters"),
    ('type = "my_parts:pd"\nki = 1.0', "failed"),
])
def test_bad_controller_paths_are_named(user_module, text, words):
    bad = SCENARIO.replace('type = "my_parts:pd"\nkp = 8.0\nkd = 4.0', text)
    with pytest.raises(ScenarioError, match="controller.type") as err:
        load_scenario(bad)
    assert words in str(err.value)


def test_bad_torque_path_is_named(user_module):
    with pytest.raises(ScenarioError, match="disturbance.torque.*has no 'pull'"):
        load_scenario(SCENARIO.replace("my_parts:push", "my_parts:pull"))


@pytest.mark.slow
def test_verify_runs_a_users_controller(user_module, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(user_module), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "homatt.cli", "verify", "--controller", "my_parts:STIFF", "--samples", "16",
           "--chunk-size", "8", "--workers", "1", "--tolerance", "1e-3", "--t-final", "8", "--quiet",
           "--out", str(tmp_path / "v")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert summary["samples"] == 16 and summary["settings"]["controller"] == "my_parts:STIFF"
    bad = subprocess.run(cmd[:5] + ["my_parts:nope"] + cmd[6:], capture_output=True, text=True, timeout=300, env=env)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--controller" in bad.stderr
