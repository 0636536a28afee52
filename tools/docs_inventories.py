"""Write the intersphinx inventories of ``docs/_inventories/``: ``python tools/docs_inventories.py``.

The site links the Python, NumPy and SciPy names homatt's signatures and pages use to those
projects' documentation.  Sphinx's intersphinx reads the list of a project's names from its
``objects.inv``, normally downloaded at build time; the build here must work offline (CI has no
route to the projects' sites), so this writes small inventories in the same format (version 2:
a header, then zlib-compressed lines ``name domain:role priority uri display``) naming only the
entries homatt refers to, with their addresses on the projects' sites.  Add a name here when a
docstring starts referring to one.
"""

from __future__ import annotations

import zlib
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "docs" / "_inventories"

PYTHON = [(name, "py:class", "library/functions.html#$") for name in
          ("float", "int", "str", "bool", "dict", "list", "tuple", "object", "complex", "bytes", "set")]
PYTHON += [(name, "py:exception", "library/exceptions.html#$") for name in
           ("ValueError", "TypeError", "RuntimeError", "KeyError", "OSError", "FutureWarning", "ImportError",
            "Exception")]
PYTHON += [("typing.NamedTuple", "py:class", "library/typing.html#$"),
           ("typing.Any", "py:data", "library/typing.html#$"),
           ("collections.abc.Callable", "py:class", "library/collections.abc.html#$"),
           ("pathlib.Path", "py:class", "library/pathlib.html#$"),
           ("dataclasses.dataclass", "py:function", "library/dataclasses.html#$"),
           ("None", "py:data", "library/constants.html#$")]

NUMPY = [("numpy.ndarray", "py:class", "reference/generated/numpy.ndarray.html#$"),
         ("numpy.float64", "py:attribute", "reference/arrays.scalars.html#$"),
         ("numpy.random.Generator", "py:class", "reference/random/generator.html#$"),
         ("numpy.random.default_rng", "py:function", "reference/random/generator.html#$"),
         ("numpy.random.PCG64", "py:class", "reference/random/bit_generators/pcg64.html#$")]

SCIPY = [("scipy.linalg.expm", "py:function", "reference/generated/scipy.linalg.expm.html#$"),
         ("scipy.spatial.transform.Rotation", "py:class",
          "reference/generated/scipy.spatial.transform.Rotation.html#$"),
         ("scipy.integrate.solve_ivp", "py:function", "reference/generated/scipy.integrate.solve_ivp.html#$")]


def write(path: Path, project: str, version: str, entries: list) -> None:
    header = (f"# Sphinx inventory version 2\n# Project: {project}\n# Version: {version}\n"
              "# The remainder of this file is compressed using zlib.\n").encode()
    body = "".join(f"{name} {role} 1 {uri} -\n" for name, role, uri in entries).encode()
    path.write_bytes(header + zlib.compress(body, 9))


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    write(OUT / "python.inv", "Python", "3", PYTHON)
    write(OUT / "numpy.inv", "NumPy", "2", NUMPY)
    write(OUT / "scipy.inv", "SciPy", "1", SCIPY)
    print(f"wrote {', '.join(p.name for p in sorted(OUT.glob('*.inv')))} in {OUT}")


if __name__ == "__main__":
    main()
