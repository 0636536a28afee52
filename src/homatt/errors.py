"""homatt's own exceptions.

Bad arguments raise ``ValueError`` or ``TypeError`` naming the argument, what it got and what is
allowed.  The classes below are for what is not an argument: a file that cannot be read, an
output folder that cannot be used, a run that another process holds, a closed loop that left
what the integrator can follow, a cluster that cannot be reached.  All derive from
:class:`HomattError`; the command line prints them as one line (exit status 2).
"""

from __future__ import annotations

__all__ = ["HomattError", "FileFormatError", "OutputError", "RunLockedError", "SimulationDivergedError",
           "SchedulerUnreachableError"]


class HomattError(Exception):
    """Base class of homatt's exceptions."""


class FileFormatError(HomattError, ValueError):
    """A file homatt reads is missing, truncated, corrupt or not what it should be (the message
    names the file and what is wrong)."""


class OutputError(HomattError, ValueError):
    """An output path cannot be used: it names a file, lies under a file, or is not writable."""


class RunLockedError(HomattError, RuntimeError):
    """Another run holds the output folder (its lock file names the process)."""


class SimulationDivergedError(HomattError, RuntimeError):
    """The closed loop left the region the integrator can follow (see ``BatchSummary.status``)."""


class SchedulerUnreachableError(HomattError, ConnectionError):
    """A Dask scheduler did not answer within the timeout."""
