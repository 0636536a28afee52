"""Every Python block of the README and of docs/ runs as written, on its own, on the quick-start
install (none of the optional packages importable), and prints what the README says it gives."""

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "docs" / "architecture.md"]
OPTIONAL = ["pandas", "dask", "distributed", "pyarrow", "mujoco", "control", "tqdm", "flint", "cvxpy", "Basilisk"]

RUNNER = r'''
import importlib.abc, io, json, sys, contextlib
class _Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in OPTIONAL:
            raise ImportError(f"{name} is not part of the quick-start install")
        return None
sys.meta_path.insert(0, _Block())
import matplotlib
matplotlib.use("Agg")
results = []
for source in BLOCKS:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(source, "<readme block>", "exec"), {"__name__": "__readme__"})
    results.append(out.getvalue())
print(json.dumps(results))
'''


def _blocks():
    out = []
    for doc in DOCS:
        out += re.findall(r"```python\n(.*?)```", doc.read_text(), flags=re.S)
    return out


def test_every_block_runs_alone_on_the_quick_start_install():
    blocks = _blocks()
    assert len(blocks) >= 3
    code = f"OPTIONAL = {OPTIONAL!r}\nBLOCKS = {blocks!r}\n" + RUNNER
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = json.loads(proc.stdout.strip().splitlines()[-1])
    # the specs block prints the satellite's bounds as the README says
    assert printed[0].split() == ["18.06", "[0.0067", "0.0095", "0.0092]"]
    # the tracker block prints a finite torque
    torque = [float(v) for v in re.findall(r"[-+]?\d+\.\d+(?:e[-+]?\d+)?", printed[1])]
    assert len(torque) == 3
    # the simulation block prints "0.1444 [0.043]" as the README says
    energy, jumps = printed[2].split(" ", 1)
    assert energy == "0.1444"
    assert json.loads(jumps) == [0.043]
    # the saved design's tracker, fed a (w, x, y, z) quaternion, prints the README's torque
    assert printed[3].split() == ["[-0.00196", "0.", "0.", "]"] or printed[3].split() == ["[-0.00196", "0.", "0.]"]
