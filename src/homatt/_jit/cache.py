"""The kernel cache: numba's on-disk cache, each homatt kernel stamped with a hash of the sources
it can be compiled from (:func:`module_stamp`), specialisations for users' types kept out, and a
notice on stderr when this process compiles."""

from __future__ import annotations

import ast
import hashlib
import os
import sys
import time
import warnings
from pathlib import Path

import numba
from numba import types

from .options import CACHE, JIT_DISABLED
from .registry import LawRegistry

try:  # numba's cache internals (a layout this module knows; without them, numba's own cache)
    from numba.core import caching
except ImportError:  # pragma: no cover - numba without the caching module
    caching = None

__all__ = ["module_stamp", "PACKAGE_DIR"]

#: the homatt package's folder (whose kernels this cache stamps)
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _module_file(name: str) -> Path | None:
    base = PACKAGE_DIR.parent.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imports_of(path: Path) -> set:
    """The homatt modules a source file imports (anywhere in it, so a superset of what its
    kernels use); ``from X import name`` counts ``X.name`` when that is a module, else ``X``."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if _module_file(sub) is not None else target)
    return {m for m in found if m.split(".")[0] == PACKAGE_DIR.name and _module_file(m) is not None}


_STAMPS: dict = {}
_GRAPH: dict = {}


def _closure(name: str) -> list:
    """``name`` and every homatt module it imports, directly or not (sorted)."""
    seen, todo = set(), [name]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        if m not in _GRAPH:
            _GRAPH[m] = _imports_of(_module_file(m))
        todo.extend(_GRAPH[m])
    return sorted(seen)


def module_stamp(name: str) -> str:
    """Hash of the sources a kernel of module ``name`` can be compiled from: the module and its
    homatt imports, transitively (and numba's version).  A kernel's cache entry is valid while
    this is unchanged, so editing one module recompiles only the kernels that depend on it."""
    if name not in _STAMPS:
        digest = hashlib.sha256(numba.__version__.encode())
        for m in _closure(name):
            digest.update(m.encode())
            digest.update(_module_file(m).read_bytes())
        _STAMPS[name] = digest.hexdigest()
    return _STAMPS[name]


def _install_cache_locators() -> None:
    """Put locators that stamp each homatt kernel with :func:`module_stamp` of its module in
    front of numba's (numba's own stamp is the file's mtime and size alone)."""
    if caching is None:  # pragma: no cover - numba without the caching module
        return
    bases = [getattr(caching, name, None) or getattr(caching, "_" + name, None)
             for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None or any(b is None for b in bases):  # pragma: no cover - other numba layout
        return
    root = str(PACKAGE_DIR)

    def make(base):
        class Locator(base):
            def get_source_stamp(self):
                return self._homatt_stamp

            @classmethod
            def from_function(cls, py_func, py_file):
                if not os.path.abspath(py_file).startswith(root + os.sep):
                    return None
                locator = super().from_function(py_func, py_file)
                if locator is not None:
                    locator._homatt_stamp = module_stamp(_module_name(Path(os.path.abspath(py_file))))
                return locator

        Locator.__name__ = "Homatt" + base.__name__.lstrip("_")
        return Locator

    impl._locator_classes[0:0] = [make(b) for b in bases]


def _signature_modules(numba_type, out: set) -> set:
    """The homatt modules that a compile signature brings in beyond the kernel's own imports:
    those of its record classes and of the laws registered for them (compiled in through the
    registries' dispatch)."""
    if isinstance(numba_type, (tuple, list)):
        for t in numba_type:
            _signature_modules(t, out)
    elif isinstance(numba_type, types.BaseNamedTuple):
        cls = numba_type.instance_class
        out.add(getattr(cls, "__module__", ""))
        for registry in LawRegistry.instances:
            law = registry._laws.get(cls)
            if law is not None:
                out.add(getattr(getattr(law, "py_func", law), "__module__", ""))
        _signature_modules(tuple(numba_type.types), out)
    elif isinstance(numba_type, types.BaseTuple):
        _signature_modules(tuple(numba_type.types), out)
    return out


def _foreign(numba_type) -> bool:
    """True if a compile signature involves a type defined outside homatt (a user's record, a
    user's jitted function): such specialisations must not enter homatt's cache, whose index
    other processes (without the user's module) have to unpickle."""
    if isinstance(numba_type, (tuple, list)):
        return any(_foreign(t) for t in numba_type)
    if isinstance(numba_type, types.BaseNamedTuple):
        module = getattr(numba_type.instance_class, "__module__", "") or ""
        return not module.startswith("homatt") or any(_foreign(t) for t in numba_type.types)
    if isinstance(numba_type, types.BaseTuple):
        return any(_foreign(t) for t in numba_type.types)
    return isinstance(numba_type, (types.Dispatcher, types.Function))


def _make_cache_class():
    FunctionCache = getattr(caching, "FunctionCache", None)
    if FunctionCache is None:  # pragma: no cover - other numba layout: numba's own cache
        return None

    class HomattCache(FunctionCache):
        """numba's function cache, without the specialisations for users' types, tolerant of an
        index it cannot read (one written by another installation: a cache miss), and keyed also
        on the sources of the records and laws a specialisation compiles in."""

        def _index_key(self, sig, codegen):
            modules = sorted(m for m in _signature_modules(sig.args if hasattr(sig, "args") else sig, set())
                             if m.split(".")[0] == PACKAGE_DIR.name and _module_file(m) is not None)
            return super()._index_key(sig, codegen) + (tuple(module_stamp(m) for m in modules),)

        def load_overload(self, sig, target_context):
            if _foreign(sig):
                return None
            try:
                return super().load_overload(sig, target_context)
            except Exception:
                return None

        def save_overload(self, sig, data):
            if _foreign(sig):
                return
            try:
                super().save_overload(sig, data)
            except Exception:  # an unreadable index: start it afresh
                try:
                    self._cache_file.flush()
                    super().save_overload(sig, data)
                except Exception:
                    pass

    return HomattCache


#: numba's function cache with homatt's stamps (None: caching off, or a numba layout this does not know)
HomattCache = None
if CACHE:
    _install_cache_locators()
    HomattCache = _make_cache_class()


class _CompileNotice(numba.core.event.Listener):
    """Says on stderr when this process first compiles homatt kernels, and after each outermost
    compilation of homatt kernels that took a second or more, how long it took (numba's compile
    events nest; the outermost one includes everything compiled for that call)."""

    said = False

    def __init__(self):
        self.depth = 0
        self.start = None  # start of the outermost compilation, if it compiles homatt kernels

    def on_start(self, event):
        self.depth += 1
        dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if self.depth == 1 and module.startswith("homatt"):
            self.start = time.perf_counter()
            if not type(self).said:
                type(self).said = True
                where = "cached for later runs; 'homatt compile' does it ahead" if CACHE else "caching is off"
                print(f"homatt: compiling numba kernels ({where}) ...", file=sys.stderr, flush=True)

    def on_end(self, event):
        self.depth -= 1
        if self.depth == 0 and self.start is not None:
            took = time.perf_counter() - self.start
            self.start = None
            if took >= 1.0:
                print(f"homatt: compiled in {took:.1f} s", file=sys.stderr, flush=True)


if not JIT_DISABLED and os.environ.get("HOMATT_QUIET_COMPILE", "") in ("", "0"):
    numba.core.event.register("numba:compile", _CompileNotice())

# objmode blocks (Python callbacks) hold the GIL while they run; numba says so for every
# nogil kernel that contains one.  That is expected here.
warnings.filterwarnings("ignore", message=".*object mode won't allow parallel execution.*")
