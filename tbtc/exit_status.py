"""The exit statuses of the ``tbtc`` command: one table, read by every subcommand and ``--help``.

The same cause gives the same status in every subcommand:

====  ==========  ====================================================================
 0    OK          done; ``eval --check``: every chosen tree is satisfied
 1    BAD_INPUT   a spec, trace or model file is read but is wrong (syntax, check,
                  trace contents, a model the encoding cannot express), or is too big
 2    USAGE       a bad option or option value; an input file that is missing or
                  unreadable; an output that cannot be written; a solver not installed
 3    NEGATIVE    the answer is no: ``eval --check`` found a violated tree; ``repair``
                  found no repaired trace (infeasible, time limit, stalled) for some input
 4    INTERNAL    a bug in tbtc (please report it); ``TBTC_DEBUG=1`` shows the traceback
130   INTERRUPTED stopped by Ctrl-C (SIGINT); no partial output file is left
====  ==========  ====================================================================

>>> from tbtc.errors import TraceError, UsageError
>>> int(status_of(TraceError("bad cell"))), int(status_of(UsageError("bad flag")))
(1, 2)
"""
from __future__ import annotations

import enum

from tbtc.errors import RepairFailed, SolverUnavailable, TbtError, UsageError

__all__ = ["ExitStatus", "status_of", "TABLE"]


class ExitStatus(enum.IntEnum):
    OK = 0
    BAD_INPUT = 1
    USAGE = 2
    NEGATIVE = 3
    INTERNAL = 4
    INTERRUPTED = 130


def status_of(err: TbtError | type[TbtError]) -> ExitStatus:
    """The exit status for a library error, or its class (the table above)."""
    kind = err if isinstance(err, type) else type(err)
    if issubclass(kind, (UsageError, SolverUnavailable)):
        return ExitStatus.USAGE
    if issubclass(kind, RepairFailed):
        return ExitStatus.NEGATIVE
    return ExitStatus.BAD_INPUT


TABLE = """exit status:
  0    done (eval --check: every chosen tree satisfied)
  1    bad input: a spec, trace or model file is wrong (syntax, check, trace
       contents, a model the encoding cannot express) or too big
  2    usage: a bad option or value, a missing or unreadable input file, an
       output that cannot be written, a solver that is not installed
  3    the answer is no: eval --check found a violated tree; repair found no
       repaired trace (infeasible, time limit, stalled) for some input
  4    internal error: a bug in tbtc (TBTC_DEBUG=1 shows the traceback)
  130  interrupted (Ctrl-C); no partial output file is left"""
