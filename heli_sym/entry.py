"""The ``heli-sym`` executable: :func:`heli_sym.cli.main`, with a Ctrl-C or SIGTERM during its imports one line too.

Importing the command line takes about half a second (numpy, CasADi's bindings); a
Ctrl-C then arrives before :func:`heli_sym.cli.main` has put its handlers in place, and
Python would print the import's traceback.  This module imports nothing heavy itself.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["main"]


def main() -> int:
    """Import and run :func:`heli_sym.cli.main`; a Ctrl-C during the import is ``heli-sym: interrupted``, 130.

    Returns
    -------
    int
        The process's exit code.
    """
    previous = signal.signal(signal.SIGTERM, _terminated_while_importing)
    try:
        from heli_sym.cli import main as run
    except KeyboardInterrupt:
        print("heli-sym: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)  # cli.main puts its own in place
    return run()


def _terminated_while_importing(signum: int, frame: object) -> None:
    """SIGTERM before :func:`heli_sym.cli.main` runs: nothing is written yet, so the line and 143 at once.

    Python's default action killed the process without its line (a parent saw -15, not 143).
    """
    sys.stderr.write("heli-sym: terminated\n")
    sys.stderr.flush()
    os._exit(143)
