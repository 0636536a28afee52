"""The one progress display of homatt's long commands (tqdm on stderr)."""

from __future__ import annotations

import sys

__all__ = ["progress_bar", "as_callback"]


class _Silent:
    def update(self, n=1):
        pass

    def close(self):
        pass


def progress_bar(total: int, desc: str, unit: str = "it", enabled: bool = True, initial: int = 0):
    """A tqdm bar (rate and an ETA from the measured rate), or a silent stand-in."""
    if not enabled or sys.stderr is None:
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, initial=initial, file=sys.stderr, dynamic_ncols=True,
                smoothing=0.1, mininterval=0.5)


def as_callback(progress, desc: str, unit: str):
    """``progress`` as a ``(done, total)`` callable: True gives a bar, a callable is kept, None or
    False gives None.  Returns ``(callback, close)``."""
    if progress is None or progress is False:
        return None, lambda: None
    if callable(progress):
        return progress, lambda: None
    if progress is not True:
        raise TypeError(f"progress must be True, False, None or a callable (done, total), got {progress!r}")
    state = {"bar": None, "done": 0}

    def callback(done: int, total: int) -> None:
        if state["bar"] is None:
            state["bar"] = progress_bar(total, desc, unit)
        state["bar"].update(done - state["done"])
        state["done"] = done

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    return callback, close
