"""Running the C compiler: a bounded time, progress while it lasts, and a clean stop.

:func:`run_compiler` runs one compile for at most :func:`compile_timeout` seconds,
says so on stderr every few seconds when it is long (in the main thread), keeps the
compiler's temporary files in the caller's build folder, and stops it with SIGTERM
(then SIGKILL) on an interrupt or a timeout.  What is compiled and where it is
cached is :mod:`heli_sym.jit`'s business; :func:`disk_full` tells a compile that failed
for its disk (a full file system, a quota) from one that failed for its source.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import subprocess
import tempfile
import threading
from typing import Any

from heli_sym.errors import CompileError
from heli_sym.progress import Ticker

__all__ = ["COMPILE_TIMEOUT_S", "COMPILE_TIMEOUT_S_PER_MB", "MAX_OUTPUT_BYTES", "compile_timeout", "disk_full",
           "run_compiler"]

#: Seconds a compile may take at least, and more per MB of C source (:func:`compile_timeout`).
COMPILE_TIMEOUT_S = 300.0
COMPILE_TIMEOUT_S_PER_MB = 120.0


def compile_timeout(source_bytes: int) -> float:
    """Seconds after which a compile of ``source_bytes`` of C is given up as hung.

    Generous: the NMPC solver of 30 intervals (0.7 MB) compiles in about 16 s here, one of
    200 intervals (about 12 MB) in minutes; a compiler that hangs (a wrapper waiting on
    something) would otherwise hang the command.
    """
    return COMPILE_TIMEOUT_S + COMPILE_TIMEOUT_S_PER_MB * source_bytes / 1e6


def run_compiler(cmd: list[str], what: str, timeout: float, tmpdir: str) -> subprocess.CompletedProcess:
    """Run the compiler for at most ``timeout`` s; a build in the main thread says ``what`` every few seconds.

    A large source (the NMPC solver: 16 s and more) would otherwise leave a command
    silent (:class:`heli_sym.progress.Ticker`: the first line after
    :data:`~heli_sym.progress.TICK_S` seconds, so a short build says nothing).  Builds in
    other threads (the report's background queue, a campaign's workers) belong to work
    whose own progress is shown.

    Parameters
    ----------
    cmd : list of str
        The compiler and its arguments.
    what : str
        The progress line's text (``"compiling <name> (... MB of C) with cc ..."``); its part
        before `` (`` names the build in a timeout's error.
    timeout : float
        Seconds before the compiler is stopped and :class:`~heli_sym.errors.CompileError` raised.
    tmpdir : str
        The compiler's ``TMPDIR`` (the caller's build folder, removed with it).  The compiler
        runs with ``LC_ALL=C``: its messages are not translated (:func:`disk_full` reads them).

    Returns
    -------
    subprocess.CompletedProcess
        Its exit code and text output.

    Raises
    ------
    CompileError
        It did not finish in ``timeout`` s.
    """
    ticker = None
    if threading.current_thread() is threading.main_thread():
        ticker = Ticker("heli-sym", 1, "builds", stage=what)
    # its temporary files in the build folder (removed with it); its own process group, so an interrupt or a
    # timeout stops the driver and what it started (cc1, as; a wrapper's children) together: SIGTERM to the
    # group first, so gcc deletes its files (a SIGKILL of the driver alone orphaned cc1 and its /tmp files)
    # its output into files, and the wait is for the compiler's own exit: a wrapper that leaves a child in the
    # background (a cache daemon, say) holds pipes open long after the compile, and communicate() waited for it
    with tempfile.TemporaryFile(dir=tmpdir) as fo, tempfile.TemporaryFile(dir=tmpdir) as fe:
        # the C locale: the messages of a full disk are the C library's own texts (disk_full), never translated
        proc = subprocess.Popen(cmd, stdout=fo, stderr=fe, env={**os.environ, "TMPDIR": tmpdir, "LC_ALL": "C"},
                                start_new_session=True)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _stop(proc)
            raise CompileError(f"{what.split(' (')[0]}: the compiler did not finish in {timeout:.4g} s "
                               f"({' '.join(cmd[:1])}); check the compiler (CC) or run with --backend casadi") from None
        except BaseException:
            _stop(proc)
            raise
        finally:
            if ticker is not None:
                ticker.close()
        out, err = (_text(f) for f in (fo, fe))
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def disk_full(proc: subprocess.CompletedProcess) -> int | None:
    """``errno.ENOSPC`` or ``errno.EDQUOT`` when a failed compile's output says its disk or quota is full.

    The compiler, the assembler and the linker name a failed write by the C library's
    text of its error (``No space left on device``, ``Disk quota exceeded``), untranslated
    in the C locale :func:`run_compiler` gives them; such a compile failed for the
    folder it wrote into, not for its source.

    Parameters
    ----------
    proc : subprocess.CompletedProcess
        What :func:`run_compiler` returned.

    Returns
    -------
    int or None
        The errno, or None when the output names neither.
    """
    text = f"{proc.stdout}\n{proc.stderr}".lower()
    for code in (errno.ENOSPC, errno.EDQUOT):
        if os.strerror(code).lower() in text:
            return code
    return None


#: Bytes of a compiler's output kept (its messages; a runaway one is cut).
MAX_OUTPUT_BYTES = 1 << 20


def _text(f: Any) -> str:
    """The first :data:`MAX_OUTPUT_BYTES` of a compiler output file, as text."""
    f.seek(0)
    return f.read(MAX_OUTPUT_BYTES).decode("utf-8", errors="replace")


def _stop(proc: subprocess.Popen) -> None:
    """End a compiler and its process group: SIGTERM (gcc cleans up after itself), SIGKILL after 5 s."""
    with contextlib.suppress(OSError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass
    with contextlib.suppress(OSError):  # whatever of the group is left (the driver, or a child that ignored it)
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    for pipe in (proc.stdout, proc.stderr):  # not read to their end: a grandchild may hold them open
        if pipe is not None:
            pipe.close()
