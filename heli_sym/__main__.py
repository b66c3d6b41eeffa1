"""``python -m heli_sym``: the same as the ``heli-sym`` command."""

from heli_sym.entry import main

__all__: list[str] = []

raise SystemExit(main())
