"""heli_sym.progress: plain lines off a terminal, and a closed stream never raises from the timer thread."""

from __future__ import annotations

import io
import threading
import time

from heli_sym.progress import Progress


def test_plain_lines_after_the_delay_and_counts():
    out = io.StringIO()
    bar = Progress("job", 2, stream=out, delay=0, intro="2 stages")
    bar.start("a")
    bar.finish("a")
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("job: [0/2, ") and lines[0].endswith("] 2 stages")
    assert lines[1].endswith("] a ...") and any(ln.startswith("job: [1/2, ") for ln in lines[2:])


def test_a_stream_closed_before_the_delayed_first_line_is_silently_dropped():
    out = io.StringIO()
    errors: list[BaseException] = []
    old = threading.excepthook
    threading.excepthook = lambda args: errors.append(args.exc_value)
    try:
        bar = Progress("job", 3, stream=out, delay=0.05)
        bar.start("stage")
        out.close()  # e.g. the command failed and its stderr was closed before the timer fired
        time.sleep(0.3)
        bar.note("later")  # and later lines too
    finally:
        threading.excepthook = old
    assert errors == [] and bar.quiet is True
