"""The import graph against docs/architecture.md's layers: every import of a homatt module
(at module level or inside a function) points to the same or a lower layer, the graph has no
cycle, and every module is named in the document.  The graph is read here from the sources
with ``ast``, not through homatt's own cache stamps."""

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "homatt"
DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"

#: the numbered layers of docs/architecture.md ("Layers"); controllers/* are layer 5, anything
#: not listed (vehicle_design, experiments, studies, hosts, cli, warmup, the package) is layer 8
LAYERS = {
    "_checks": 0, "errors": 0, "files": 0, "progress": 0, "_compat": 0, "loop": 0, "vehicles": 0,
    "_jit": 1, "_jit.options": 1, "_jit.registry": 1, "_jit.cache": 1, "_jit.decorator": 1, "_jit.callbacks": 1,
    "_jit.threads": 1, "_jit.native": 1, "loop.parts": 1,
    "so3": 2,
    "homogeneous": 3, "multirotor": 3,
    "design": 4, "design.theorem3": 4, "design.set_bounds": 4, "design.certificate": 4, "design.linear_design": 4,
    "design.real_loop": 4, "design.integral": 4,
    "loop.tracking_error": 6, "loop.plant": 6, "loop.integrators": 6, "loop.sensors": 6, "loop.disturbances": 6,
    "loop.trajectories": 6, "loop.tracker": 6, "loop.events": 6, "loop.monitors": 6,
    "loop.engine": 7, "loop.simulate": 7, "loop.results": 7,
}


def layer(module: str) -> int:
    short = module.removeprefix("homatt.")
    if short.startswith("controllers"):
        return 5
    return LAYERS.get(short, 8)


def module_of(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    base = SRC.parent.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports(path: Path) -> set:
    """homatt modules imported anywhere in ``path`` (``from X import y``: ``X.y`` if a module)."""
    me = module_of(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [f"{target}.{a.name}" if is_module(f"{target}.{a.name}") else target for a in node.names]
        else:
            continue
        out.update(n for n in names if n.split(".")[0] == "homatt" and is_module(n))
    out.discard(me)
    return out


GRAPH = {module_of(p): imports(p) for p in sorted(SRC.rglob("*.py"))}

#: the packages' order (docs/architecture.md, "Layers"): math <- design <- controllers <- loop <-
#: studies / experiments / integrations / plotting <- the commands; ``homatt`` itself (the
#: namespace, imported first) is no layer
PACKAGES = {"math": 0, "design": 1, "controllers": 2, "loop": 3, "studies": 4, "experiments": 4,
            "integrations": 4, "plotting": 4, "commands": 5}
_MATH = {"so3", "homogeneous", "multirotor", "_checks", "_jit", "errors", "files", "progress", "_compat", "vehicles"}


def package_of(module: str) -> str | None:
    parts = module.split(".")
    if len(parts) == 1:
        return None
    if parts[1] in _MATH:
        return "math"
    return parts[1] if parts[1] in PACKAGES else "commands"


def package_violations(graph: dict) -> list:
    """``(importer, imported)`` pairs where a package imports one above it."""
    out = []
    for module, targets in graph.items():
        here = package_of(module)
        for t in targets:
            there = package_of(t)
            if here is not None and there is not None and PACKAGES[there] > PACKAGES[here]:
                out.append((module, t))
    return sorted(out)


def test_packages_import_downwards_only():
    assert not package_violations(GRAPH), package_violations(GRAPH)


def test_a_planted_upward_import_is_caught(tmp_path):
    """The package-level check fails on an upward import planted in a copy of a design module."""
    planted = tmp_path / "homatt" / "design"
    planted.mkdir(parents=True)
    source = (SRC / "design" / "theorem3.py").read_text() + "\nfrom ..loop.simulate import simulate  # planted\n"
    (planted / "theorem3.py").write_text(source)
    tree = ast.parse(source)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 2 and node.module:
            found.add("homatt." + node.module)
    graph = dict(GRAPH)
    graph["homatt.design.theorem3"] = GRAPH["homatt.design.theorem3"] | {m for m in found if is_module(m)}
    assert ("homatt.design.theorem3", "homatt.loop.simulate") in package_violations(graph)


def test_graph_is_read():
    # a few edges known from the sources, so an empty graph cannot pass the tests below
    assert "homatt.so3" in GRAPH["homatt.loop.engine"] and "homatt._jit" in GRAPH["homatt.so3"]
    assert "homatt.controllers.base" in GRAPH["homatt.controllers.homogeneous"]
    assert len(GRAPH) > 40


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_point_downwards(module):
    up = sorted(m for m in GRAPH[module] if layer(m) > layer(module))
    assert not up, f"{module} (layer {layer(module)}) imports a higher layer: " + ", ".join(
        f"{m} (layer {layer(m)})" for m in up)


def test_no_import_cycle():
    state: dict = {}
    stack: list = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH.get(m, ())):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_every_module_is_in_the_architecture_document():
    text = DOC.read_text()
    named = set(re.findall(r"`([A-Za-z0-9_./]+?)(?:\.py)?`", text))
    missing = []
    for m in GRAPH:
        short = m.removeprefix("homatt.")
        if is_module(m) and (SRC.parent.joinpath(*m.split(".")) / "__init__.py").is_file():
            continue  # a package: its modules are named
        leaf = short.rpartition(".")[2]
        if not ({short, leaf, short.replace(".", "/"), f"{short.replace('.', '/')}/"} & named):
            missing.append(m)
    assert not missing, f"modules docs/architecture.md does not name: {missing}"


def test_the_former_module_paths_import_the_moved_modules_with_a_warning():
    import importlib
    import sys
    import warnings

    import homatt
    from homatt._compat import MOVED

    assert len(MOVED) == 21 and all(importlib.util.find_spec(new) is not None for new in MOVED.values())
    for old in ("homatt.engine", "homatt.verify", "homatt.vehicle_design"):
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            module = importlib.import_module(old)
        assert module is importlib.import_module(MOVED[old])
        assert any(issubclass(w.category, FutureWarning) and MOVED[old] in str(w.message) for w in seen), old
    assert callable(homatt.simulate) and homatt.simulate.__module__ == "homatt.loop.simulate"
    from homatt.design import design_attitude
    assert design_attitude is homatt.design.theorem3.design_attitude
    # homatt.simulate as a 0.2 module path, and a name that left its 0.2 module
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        from homatt.simulate import simulate_batch
        sys.modules.pop("homatt.trajectories", None)
        import homatt.trajectories as former

        paper_reference = former.paper_reference
    assert simulate_batch is homatt.loop.simulate.simulate_batch and callable(homatt.simulate)
    assert homatt.simulate.__module__ == "homatt.loop.simulate"
    assert paper_reference is homatt.experiments.constants.paper_reference
    assert former.ConstantAttitude is homatt.loop.trajectories.ConstantAttitude
    with warnings.catch_warnings(record=True) as moved:
        warnings.simplefilter("always")
        from homatt.design.vehicle_design import check_by_simulation
    assert check_by_simulation is homatt.studies.design_check.check_by_simulation
    assert any("homatt.studies.design_check.check_by_simulation" in str(w.message) for w in moved)
    messages = [str(w.message) for w in seen if issubclass(w.category, FutureWarning)]
    assert any("homatt.loop.simulate" in m for m in messages)
    assert any("homatt.experiments.constants.paper_reference" in m for m in messages)


#: what may be imported inside a function: the optional dependencies (extras), and matplotlib
#: (importing pyplot picks a GUI backend: the studies pick "Agg" first)
LAZY = {"dask", "distributed", "pandas", "pyarrow", "mujoco", "control", "Basilisk", "cvxpy", "flint", "tqdm",
        "matplotlib"}


def test_imports_inside_functions_are_only_of_optional_dependencies():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom):
                    top = None if node.level else (node.module or "").split(".")[0]
                elif isinstance(node, ast.Import):
                    top = node.names[0].name.split(".")[0]
                else:
                    continue
                if top not in LAZY:
                    found.append(f"{path.relative_to(SRC.parent)}:{node.lineno} ({top or 'homatt'})")
    assert not found, "imports inside functions of modules that are not optional: " + ", ".join(sorted(set(found)))


_KIND_FILE = '''"""A controller kind of one's own, in one file: a PD with its gains by name."""
import math
from typing import NamedTuple

import numpy as np

from homatt import jit
from homatt.controllers.base import CONTROL_LAWS, Controller
from homatt.controllers.kinds import ControllerKind, Parameter, register_controller_kind


class PlainPDRecord(NamedTuple):
    kp: float
    kd: float


@CONTROL_LAWS.register(PlainPDRecord)
@jit
def _law(p, xi, u, memory):
    for a in range(3):
        u[a] = -p.kp * xi[a] - p.kd * xi[3 + a]
    return math.nan


class PlainPD(Controller):
    name = "plain_pd"

    def __init__(self, kp, kd):
        self._record = PlainPDRecord(float(kp), float(kd))

    def record(self):
        return self._record


register_controller_kind(ControllerKind("plain_pd", "u = -kp theta_e - kd omega_e",
                                        {"kp": Parameter(1.0), "kd": Parameter(2.0)},
                                        lambda p, context: (PlainPD(p["kp"], p["kd"]), None)))
'''

_PART_FILE = '''"""A disturbance of one's own, in one file, named by a scenario's [wind] table."""
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from homatt import jit
from homatt.loop.parts import DISTURBANCE_LAWS, Disturbance, register_scenario_part


class WindRecord(NamedTuple):
    torque: np.ndarray   # (N, 3) N m


@dataclass(frozen=True)
class Wind(Disturbance):
    torque: Any = (0.0, 0.0, 0.0)

    @classmethod
    def batch_records(cls, acting, seeds):
        return [WindRecord(np.array([np.sum([d.torque for d in items], axis=0) if items else np.zeros(3)
                                     for items in acting], dtype=np.float64))]


@DISTURBANCE_LAWS.register(WindRecord)
@jit
def _wind(p, i, t, R, w, reference, torque, acceleration):
    for a in range(3):
        torque[a] += p.torque[i, a]


def _wind_of(values):
    gust = np.asarray(values["gust"], dtype=np.float64)
    if gust.shape != (3,):
        raise ValueError(f"wind.gust: 3 numbers, got {values['gust']!r}")
    return Wind(gust)


register_scenario_part("wind", ("gust",), _wind_of)
'''


@pytest.mark.slow
def test_a_new_controller_kind_and_disturbance_are_one_file_each(tmp_path):
    """A controller kind and a disturbance, each one file of a temporary package, run from a scenario
    through the CLI with no edit in homatt: the scenario names the kind by ``type`` and its keys, the
    disturbance by its own ``[wind]`` table.  On a unit-inertia body at rest on the reference, the
    PD held against a constant torque d settles at ``theta_e = J^-1 d / kp`` (here 1e-3 rad), which
    the run must show; a key the part does not know is one line and exit 2."""
    package = tmp_path / "my_parts"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "plain_pd.py").write_text(_KIND_FILE)
    (package / "wind.py").write_text(_PART_FILE)
    scenario = tmp_path / "wind.toml"
    scenario.write_text('import = ["my_parts.plain_pd", "my_parts.wind"]\nt_final = 12.0\ndt = 0.01\n'
                        '[plant]\ninertia = [1.0, 1.0, 1.0]\n[initial]\nomega = [0.0, 0.0, 0.0]\n'
                        '[controller]\ntype = "plain_pd"\nkp = 1.0\nkd = 2.0\n[wind]\ngust = [0.001, 0.0, 0.0]\n')
    cli = [sys.executable, "-c", "import sys; from homatt.cli import main; sys.exit(main())"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "out"
    proc = subprocess.run(cli + ["simulate", str(scenario), "--out", str(out)], capture_output=True, text=True,
                          timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "plain_pd"
    late = summary["runs"][0]["last_quarter"]["attitude"]
    assert abs(late - 1e-3) < 2e-5, late  # the wind acted, with the steady error a PD predicts
    scenario.write_text(scenario.read_text().replace("gust = ", "speed = 3.0\ngust = "))
    proc = subprocess.run(cli + ["simulate", str(scenario), "--out", str(tmp_path / "bad")], capture_output=True,
                          text=True, timeout=600, env=env)
    assert proc.returncode == 2 and "wind.speed" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, \
        proc.stderr


def test_a_built_in_controller_and_disturbance_are_found_as_one_new_file_each(tmp_path):
    """The same two parts as files of homatt itself (``controllers/plain_pd.py``, ``loop/wind.py`` in
    a copy of the package): importing homatt registers both, and a scenario names them, with no
    other file edited.  (Loading only: running them is the test above.)"""
    import shutil

    copy = tmp_path / "homatt"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (copy / "controllers" / "plain_pd.py").write_text(
        _KIND_FILE.replace("from homatt import jit", "from .._jit import jit")
        .replace("from homatt.controllers.base", "from .base").replace("from homatt.controllers.kinds", "from .kinds"))
    (copy / "loop" / "wind.py").write_text(
        _PART_FILE.replace("from homatt import jit", "from .._jit import jit").replace("from homatt.loop.parts", "from .parts"))
    probe = ("import homatt\nfrom homatt.controllers import CONTROLLER_KINDS\nfrom homatt.scenario import load_scenario\n"
             "assert homatt.__file__.startswith(%r), homatt.__file__\n"
             "scn = load_scenario('t_final = 1\\n[controller]\\ntype = \"plain_pd\"\\nkp = 3.0\\n[wind]\\ngust = [0.0, 0.0, 1e-3]\\n')\n"
             "print(type(scn.controller).__name__, scn.controller.record().kp, type(scn.options['perturbation'][0]).__name__)\n"
             % str(copy))
    env = dict(os.environ, PYTHONPATH=str(tmp_path), HOMATT_NO_CACHE="1")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, env=env,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["PlainPD", "3.0", "Wind"]


def test_the_former_engine_drivers_forward_to_the_template_with_a_warning():
    import warnings

    from homatt._compat import renamed_call
    from homatt.loop import engine

    seen = []
    former = renamed_call("pkg.old", "pkg.new(MODE, ...)", lambda *a: seen.append(a) or "done", "MODE")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert former(1, 2) == "done"
    assert seen == [("MODE", 1, 2)] and w[0].category is FutureWarning and "pkg.new(MODE, ...)" in str(w[0].message)
    for name, mode in (("advance_held", "HELD"), ("advance_sampled", "SAMPLED")):
        assert f"drive({mode}, ...)" in getattr(engine, name).__doc__
