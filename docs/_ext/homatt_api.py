"""A Sphinx extension: homatt's API reference, one page per public module, and the rule that a
public name without a docstring fails the build.

Public modules are those of ``homatt`` whose dotted name has no part with a leading underscore;
their public names are their ``__all__``.  A name defined in another homatt module (a package's
re-export, ``homatt.simulate``) is listed with a link to where it is documented, so every object
has one entry.  Modules of optional extras this environment lacks are documented as "not
importable here" (CI installs every extra, so there the whole API is built).

The pages are written into ``docs/api/`` at ``builder-inited`` (git-ignored, rebuilt every time),
so a new module or name needs no edit here.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

from sphinx.util import logging

logger = logging.getLogger("homatt_api")


def public_modules() -> list:
    """The public modules of homatt, sorted."""
    import homatt

    names = ["homatt"]
    for info in pkgutil.walk_packages(homatt.__path__, "homatt."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def _docstring(obj):
    if hasattr(obj, "py_func"):  # a compiled kernel: its Python function's docstring
        obj = obj.py_func
    if isinstance(obj, property):
        obj = obj.fget
    return inspect.getdoc(obj) or None


def _method_doc(cls, name):
    """A method's docstring, or that of the function a wrapper closes over (Basilisk wraps a
    module's overridden C++ methods, ``Reset``, in an error logger that keeps no docstring)."""
    raw = cls.__dict__[name]
    if isinstance(raw, property):
        return _docstring(raw)
    doc = inspect.getdoc(getattr(cls, name))
    if doc:
        return doc
    cells = [c.cell_contents for c in (getattr(raw, "__closure__", None) or ()) if inspect.isfunction(c.cell_contents)]
    return inspect.getdoc(cells[0]) if cells else None


def undocumented(modname: str, module) -> list:
    """The public names of ``module`` (and the public methods and properties its classes define)
    that have no docstring."""
    missing = [] if _docstring(module) else [modname]
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if obj is None or inspect.ismodule(obj) or getattr(obj, "__module__", modname) != modname:
            continue
        if not (inspect.isclass(obj) or callable(obj)):
            continue  # a constant: the comment beside it in the source documents it
        if _docstring(obj) is None:
            missing.append(f"{modname}.{name}")
        if inspect.isclass(obj):
            for mname, raw in vars(obj).items():
                if mname.startswith("_") or not (inspect.isfunction(raw) or isinstance(raw, (property, classmethod,
                                                                                            staticmethod))):
                    continue
                if _method_doc(obj, mname) is None:
                    missing.append(f"{modname}.{name}.{mname}")
    return missing


def _data_owner(name: str, obj):
    """The homatt module a value (a constant, a registry) is defined in: the deepest one listing
    ``name`` in its ``__all__`` with this very object (a package re-exports it from there)."""
    owners = [m for m, mod in list(sys.modules.items()) if m.startswith("homatt") and mod is not None
              and name in getattr(mod, "__all__", ()) and getattr(mod, name, None) is obj]
    return max(owners, key=lambda m: m.count("."), default=None)


def _drop_type_docstrings(app, what, name, obj, options, lines) -> None:
    """A constant without a ``#:`` comment would show its type's docstring (``float``'s, ``dict``'s):
    show nothing instead."""
    if what in ("data", "attribute") and lines and not inspect.isclass(obj) and not callable(obj):
        own = inspect.getdoc(type(obj)) or ""
        if "\n".join(lines).strip() == own.strip():
            lines.clear()


def _page(modname: str, module, error: str | None) -> str:
    title = f"``{modname}``"
    lines = [title, "=" * len(title), ""]
    if module is None:
        lines += [f".. py:module:: {modname}", "", f"Not importable in this build: {error}", ""]
        return "\n".join(lines)
    lines += [f".. automodule:: {modname}", "   :no-members:", ""]
    own, elsewhere = [], []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if obj is None or inspect.ismodule(obj):
            continue
        owner = getattr(obj, "__module__", None) if (inspect.isclass(obj) or callable(obj)) else _data_owner(name, obj)
        owner = owner or modname
        if owner != modname and owner.startswith("homatt") and owner in sys.modules and hasattr(
                sys.modules[owner], name):
            elsewhere.append((name, owner))
        else:
            own.append((name, obj))
    if elsewhere:
        lines += ["Defined elsewhere and importable from here:", ""]
        lines += [f"- ``{modname}.{name}``: :py:obj:`{owner}.{name}`" for name, owner in elsewhere]
        lines.append("")
    for name, obj in own:
        if inspect.isclass(obj):
            lines += [f".. autoclass:: {modname}.{name}", "   :members:", "   :show-inheritance:", ""]
        elif callable(obj):
            lines += [f".. autofunction:: {modname}.{name}", ""]
        else:
            lines += [f".. autodata:: {modname}.{name}", "   :no-value:", ""]
    return "\n".join(lines)


def write_pages(app) -> None:
    """Write ``api/<module>.rst`` and ``api/index.rst``; warn (an error under ``-W``) for every
    public name without a docstring."""
    out = Path(app.srcdir) / "api"
    out.mkdir(exist_ok=True)
    names = public_modules()
    for modname in names:
        try:
            module, error = importlib.import_module(modname), None
        except ImportError as exc:  # an optional extra this environment lacks
            module, error = None, str(exc)
        if module is not None:
            for name in undocumented(modname, module):
                logger.warning(f"public name without a docstring: {name}", type="homatt", subtype="docstring")
        text = _page(modname, module, error)
        path = out / f"{modname}.rst"
        if not path.exists() or path.read_text() != text:  # unchanged pages are not rebuilt
            path.write_text(text)
    index = ["API reference", "=============", "",
             "Every public module of homatt and every name in its ``__all__``, from the docstrings (they cite the "
             "paper's equations and state the conventions).", "", ".. toctree::", "   :maxdepth: 1", ""]
    index += [f"   {modname}" for modname in names]
    text = "\n".join(index) + "\n"
    if not (out / "index.rst").exists() or (out / "index.rst").read_text() != text:
        (out / "index.rst").write_text(text)


def setup(app):
    app.connect("builder-inited", write_pages)
    app.connect("autodoc-process-docstring", _drop_type_docstrings)
    return {"version": "1", "parallel_read_safe": True}
