"""The kernel cache recompiles only what a change touches, and ``homatt compile`` fills it.

A copy of the package is run from a temporary folder with its own cache: after one module is
edited, a later process recompiles the kernels that depend on it and loads the others (numba's
compile events, counted in the child, say which were compiled)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import homatt
from homatt import _jit
from homatt.cli import main
from homatt.warmup import GROUPS, compile_kernels

SRC = Path(homatt.__file__).resolve().parent

CHILD = r"""
import json, sys
import numba
from numba.core import event
compiled = []

class Count(event.Listener):
    def on_start(self, ev):
        d = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
        f = getattr(d, "py_func", None)
        if f is not None and f.__module__.startswith("homatt"):
            compiled.append(f.__module__ + ":" + f.__qualname__)
    def on_end(self, ev):
        pass

event.register("numba:compile", Count())
import numpy as np
import homatt
homatt.so3.exp(np.ones((2, 3)))
homatt.LinearPD(12.0, 6.0).evaluate(np.ones((2, 6)))
print(homatt.__file__)
print(json.dumps(sorted(set(compiled))))
"""


def _run(root: Path, cache: Path) -> list:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache), HOMATT_QUIET_COMPILE="1")
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=600,
                         cwd=root)
    assert out.returncode == 0, out.stderr
    where, compiled = out.stdout.strip().splitlines()[-2:]
    assert Path(where).resolve().is_relative_to(root.resolve()), where  # the copy runs, not the install
    return json.loads(compiled)


@pytest.mark.slow
def test_editing_one_module_recompiles_only_its_kernels(tmp_path):
    root = tmp_path / "src"
    shutil.copytree(SRC, root / "homatt", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(root, cache)
    assert "homatt.so3:_exp_rows" in first and "homatt.controllers.linear:_law" in first
    assert _run(root, cache) == []  # unchanged: everything loads
    linear = root / "homatt" / "controllers" / "linear.py"
    linear.write_text(linear.read_text() + "\n# an edit\n")
    again = _run(root, cache)
    assert "homatt.controllers.linear:_law" in again  # the edited law and what compiles it in
    assert not [k for k in again if k.startswith("homatt.so3")], again  # SO(3) does not import it


def test_a_kernels_stamp_covers_its_imports_and_its_records():
    so3 = _jit._closure("homatt.so3")
    assert [m for m in so3 if not m.startswith("homatt._jit.")] == ["homatt._checks", "homatt._compat", "homatt._jit",
                                                                    "homatt.so3"]
    assert {"homatt._jit.cache", "homatt._jit.decorator", "homatt._jit.registry"} <= set(so3)  # the package's modules
    linear = _jit._closure("homatt.controllers.linear")
    assert "homatt.controllers.homogeneous" not in linear and "homatt.controllers.base" in linear
    engine = _jit._closure("homatt.loop.engine")
    assert {"homatt.loop.tracker", "homatt.so3", "homatt.loop.parts"} <= set(engine)
    assert not [m for m in engine if m.startswith("homatt.controllers.") and m != "homatt.controllers.base"]
    # a specialisation for u_hom's record also depends on the module of its law
    import numba

    record = homatt.HomogeneousController(homatt.design_attitude(-1 / 3, 12.0, 6.0, 0.05)).record()
    mods = _jit._signature_modules((numba.typeof(record),), set())
    assert "homatt.controllers.homogeneous" in mods and "homatt.homogeneous" in mods
    # the engine reaches the parts only through their records: a batch's parts bring in the
    # modules of the built-in parts' records and laws
    from homatt.loop.parts import Disturbance, Parts, Sensor, StopEvent, compose

    d, s = compose(Disturbance, [[]], [0], "d"), compose(Sensor, [[]], [0], "s")
    parts = Parts.of(d, s, homatt.HomogeneousNorm(np.diag([2.0, 2, 2, 1, 1, 1]), np.eye(6)).monitor_record(),
                     compose(StopEvent, [[]], [0], "e"))
    mods = _jit._signature_modules((numba.typeof(parts),), set())
    assert {"homatt.loop.disturbances", "homatt.loop.sensors", "homatt.loop.events", "homatt.homogeneous"} <= mods


def test_compile_arguments_are_checked(capsys):
    with pytest.raises(ValueError, match="unknown kernel groups"):
        compile_kernels(groups=["nope"])
    with pytest.raises(ValueError, match="jobs"):
        compile_kernels(jobs=0)
    assert main(["compile", "--jobs", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jobs" in err[0]
    assert set(GROUPS) == {"simulations", "trackers"}
