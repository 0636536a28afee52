"""The README's Python examples run as written, and print what the README says they give."""

import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2
    ns: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), ns)
    assert ns["M"].shape == (3,) and np.all(np.isfinite(ns["M"]))
    res = ns["res"]
    assert res.control_energy(4.0) == pytest.approx(0.145, abs=0.0015)
    assert len(res.jumps) == 1 and abs(res.jumps[0].time - 0.043) < 1e-9
