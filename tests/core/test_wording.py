"""Counted nouns: the number decides the word."""

import pytest

from heli_sym.wording import counted


@pytest.mark.parametrize("n, noun, expected", [(1, "file", "1 file"), (0, "file", "0 files"), (2, "run", "2 runs"),
                                               (1, "hypothesis", "1 hypothesis"), (3, "hypothesis", "3 hypotheses"),
                                               (2, "datum", "2 data")])
def test_counted(n, noun, expected):
    assert counted(n, noun, "data" if noun == "datum" else None) == expected


def test_a_number_beside_its_limit_shows_the_digits_that_make_it_differ():
    from heli_sym.wording import beside

    assert beside(3600.0000001, 3600) == "3600.0000001" and beside(1.00000001e7, 1e7) == "10000000.1"
    assert beside(3700, 3600) == "3700" and beside(3600, 3600) == "3600" and beside(-50.0000001, 50) == "-50.0000001"
