"""Shared fixtures and markers of the test suite (the tree mirrors ``heli_sym/``).

Markers (registered in pyproject.toml):

* ``slow`` -- a test that takes more than ~10 s (full report, NMPC export);
  ``pytest -m "not slow"`` skips them for a quick run; CI runs everything.
* ``needs_cc`` -- a test of a compiled path; it fails (not skips) when no C
  compiler is found and ``HELI_SYM_REQUIRE_CC=1`` is set (CI sets it), and is
  skipped with a reason otherwise.
"""

from __future__ import annotations

import os

import pytest

from heli_sym import jit, progress


NO_CC_REQUIRED = "a C compiler is required here (HELI_SYM_REQUIRE_CC=1) and none was found"
NO_CC_SKIP = "no C compiler (set CC, or install gcc)"


def pytest_collection_modifyitems(config, items):
    """Decide once, at collection (before any test changes ``CC``), what a ``needs_cc`` test does."""
    if jit.find_compiler() is not None:
        return
    required = os.environ.get("HELI_SYM_REQUIRE_CC") == "1"
    for item in items:
        if item.get_closest_marker("needs_cc") is not None:
            if required:
                item.stash[_FAIL_KEY] = NO_CC_REQUIRED
            else:
                item.add_marker(pytest.mark.skip(reason=NO_CC_SKIP))


_FAIL_KEY = pytest.StashKey[str]()


def pytest_runtest_setup(item):
    # a fixture added by a marker after collection is never set up: fail from the setup hook instead
    message = item.stash.get(_FAIL_KEY, None)
    if message is not None:
        pytest.fail(message, pytrace=False)


@pytest.fixture
def no_compiler(monkeypatch):
    """Make heli-sym find no C compiler (and print its fallback note again)."""
    monkeypatch.setenv("CC", "")
    monkeypatch.setattr(progress, "_NOTED", set())  # the fallback note is printed once per process


@pytest.fixture(scope="module")
def private_cache(tmp_path_factory):
    """A private, empty HELI_SYM_CACHE for the whole module."""
    path = tmp_path_factory.mktemp("jit_cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("HELI_SYM_CACHE", str(path))
    yield path
    mp.undo()


def decode_png(path) -> tuple[int, int]:
    """Decode the PNG at ``path`` fully and return its (width, height); fail if it is blank or not a PNG."""
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG", f"{path}: {im.format}, not a PNG"
        im.load()  # decodes every row: a truncated file fails here
        lo_hi = im.convert("L").getextrema()
        assert lo_hi[0] < lo_hi[1], f"{path}: a blank image (one colour)"
        return im.size


@pytest.fixture
def png_size():
    """:func:`decode_png` as a fixture (tests import no helpers from conftest)."""
    return decode_png


def appears(stream, text: str, timeout: float = 10.0) -> bool:
    """Whether ``text`` is written to the StringIO ``stream`` within ``timeout`` s (polled: no wall-clock assertion)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in stream.getvalue():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def said():
    """:func:`appears` as a fixture: a progress line awaited by a slow stage's stand-in."""
    return appears


@pytest.fixture
def full_disk_at(monkeypatch):
    """``full_disk_at(n)``: the ``n``-th file :mod:`heli_sym.fileio` opens for writing hits a full disk.

    Returns the list of descriptors opened so far (its length counts the files).
    """
    import errno

    from heli_sym import fileio

    real = fileio.os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    def arm(n: int) -> list:
        opened: list = []

        def fdopen(fd, mode):
            opened.append(fd)
            fh = real(fd, mode)
            return Full(fh) if len(opened) == n else fh

        monkeypatch.setattr(fileio.os, "fdopen", fdopen)
        return opened

    return arm
