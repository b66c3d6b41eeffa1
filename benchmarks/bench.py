"""The heli-sym benchmarks, from a checkout: ``python benchmarks/bench.py [ARGS]`` is ``heli-sym bench [ARGS]``.

Kept for scripts that call it by path; every option, the JSON document (``--json PATH|-``) and the exit
code (``--strict``) are those of ``heli-sym bench`` (see ``heli-sym bench --help``).
"""

from __future__ import annotations

import sys

from heli_sym.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", *sys.argv[1:]]))
