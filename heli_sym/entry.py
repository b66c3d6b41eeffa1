"""The ``heli-sym`` executable: :func:`heli_sym.cli.main`, with a Ctrl-C during its imports one line too.

Importing the command line takes about half a second (numpy, CasADi's bindings); a
Ctrl-C then arrives before :func:`heli_sym.cli.main` has put its handlers in place, and
Python would print the import's traceback.  This module imports nothing heavy itself.
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> int:
    """Import and run :func:`heli_sym.cli.main`; a Ctrl-C during the import is ``heli-sym: interrupted``, 130.

    Returns
    -------
    int
        The process's exit code.
    """
    try:
        from heli_sym.cli import main as run
    except KeyboardInterrupt:
        print("heli-sym: interrupted", file=sys.stderr)
        return 130
    return run()
