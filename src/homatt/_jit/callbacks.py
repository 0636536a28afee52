"""Python callables that compiled code calls back (inside ``numba.objmode`` blocks), by index."""

from __future__ import annotations

import threading

__all__ = ["python_callback", "call_python"]

_CALLBACKS: list = []
_CALLBACK_LOCK = threading.Lock()


def python_callback(function) -> int:
    """Register a Python callable for :func:`call_python` from compiled code; returns its index."""
    with _CALLBACK_LOCK:
        for i, f in enumerate(_CALLBACKS):
            if f is function:
                return i
        _CALLBACKS.append(function)
        return len(_CALLBACKS) - 1


def call_python(index, *args):
    """Run callback ``index`` (called inside ``numba.objmode`` blocks of compiled laws)."""
    return _CALLBACKS[index](*args)
