"""Counted nouns: the number decides the word."""

import pytest

from heli_sym.wording import counted


@pytest.mark.parametrize("n, noun, expected", [(1, "file", "1 file"), (0, "file", "0 files"), (2, "run", "2 runs"),
                                               (1, "hypothesis", "1 hypothesis"), (3, "hypothesis", "3 hypotheses"),
                                               (2, "datum", "2 data")])
def test_counted(n, noun, expected):
    assert counted(n, noun, "data" if noun == "datum" else None) == expected
