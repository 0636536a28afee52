"""The documentation site builds with warnings as errors (``python -m sphinx -W docs docs/_build``):
every docstring is valid reStructuredText, every page of docs/ is in the table of contents, the
gallery's ``plot_*`` examples run, and a public name without a docstring fails the build."""

import importlib.util
import subprocess
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _extension():
    spec = importlib.util.spec_from_file_location("homatt_api", ROOT / "docs" / "_ext" / "homatt_api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_site_builds_with_warnings_as_errors(tmp_path):
    out = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(ROOT / "docs"),
                           str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    ext = _extension()
    for modname in ext.public_modules():  # one page per public module, every one with its entries
        assert (out / "api" / f"{modname}.html").exists(), modname
    page = (out / "api" / "homatt.loop.simulate.html").read_text()
    assert 'id="homatt.loop.simulate.simulate"' in page
    assert 'id="homatt.design.theorem3.design_attitude"' in (out / "api" / "homatt.design.theorem3.html").read_text()
    # a package re-export links to where the name is defined instead of a second entry
    top = (out / "api" / "homatt.html").read_text()
    assert 'href="homatt.loop.simulate.html#homatt.loop.simulate.simulate"' in top
    assert 'id="homatt.simulate"' not in top
    # the equations are typeset (MathJax), and the executed example left its figure
    assert "\\operatorname{Exp}" in (out / "theory.html").read_text()
    assert (out / "_images" / "sphx_glr_plot_paper_case1_001.png").exists()


def test_undocumented_public_names_are_reported():
    """The rule behind the build's failure: a public function, class or method without a docstring is
    named (a constant is not: its comment documents it)."""
    ext = _extension()
    module = types.ModuleType("homatt.fake")
    module.__doc__ = "A module."

    def documented():
        """Has one."""

    def bare():
        pass

    class Part:
        """A class."""

        def law(self):
            pass

        def said(self):
            """Said."""

    for obj in (documented, bare, Part):
        obj.__module__ = "homatt.fake"
    module.documented, module.bare, module.Part, module.LIMIT = documented, bare, Part, 3.0
    module.__all__ = ["documented", "bare", "Part", "LIMIT"]
    assert ext.undocumented("homatt.fake", module) == ["homatt.fake.bare", "homatt.fake.Part.law"]
    module.__doc__ = None
    assert ext.undocumented("homatt.fake", module)[0] == "homatt.fake"
