"""First contact with a given Dask scheduler, with a timeout that holds for a silent peer.

``distributed.Client(address, timeout=...)`` bounds the TCP connect only: its
handshake and first reply wait forever on a peer that accepts the connection
and never answers (``montecarlo --scheduler`` hung on such a listener), and a
refused port is retried until the timeout ends (21 s to report).
:func:`probe_scheduler` therefore tries the address first: a plain TCP connect
(a refused or unreachable port is reported at once), then the Dask connect,
handshake and an ``identity`` request, all inside one ``asyncio.wait_for``;
the peer must answer as a Dask scheduler.  :func:`open_client` probes, then
opens the :class:`distributed.Client`, given up too after the same timeout (a
scheduler that freezes right after the probe).
"""

from __future__ import annotations

import asyncio
import socket
import sys
import threading
import time
from typing import Any

from heli_sym.errors import ConfigError, one_line

__all__ = ["CONTACT_TIMEOUT_S", "FIRST_WORKER_QUIET_S", "probe_scheduler", "open_client"]

#: Seconds for each contact with a given scheduler (TCP connect; Dask handshake and first reply).
CONTACT_TIMEOUT_S = 10.0
#: Seconds of waiting for a scheduler's first worker before a line says so (:func:`open_client`).
FIRST_WORKER_QUIET_S = 2.0


def _fail(address: str, why: str) -> ConfigError:
    return ConfigError(f"cannot use the Dask scheduler at {address!r}: {' '.join(why.split())}; "
                       "check --scheduler (tcp://host:port of a running dask scheduler)")


async def _identity(address: str, timeout: float) -> Any:
    from distributed.comm import connect
    from distributed.security import Security

    comm = await connect(address, timeout=timeout, **Security().get_connection_args("client"))
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe_scheduler(address: str, timeout: float = CONTACT_TIMEOUT_S) -> dict[str, Any]:
    """Check that ``address`` is a Dask scheduler that answers, each step within ``timeout``.

    Parameters
    ----------
    address : str
        ``tcp://host:port``, ``host:port`` or another Dask address (``tls://``, ...).
    timeout : float, default CONTACT_TIMEOUT_S
        Seconds for the TCP connect, then for the Dask connect, handshake and reply together.

    Returns
    -------
    dict
        The scheduler's ``identity`` reply.

    Raises
    ------
    ConfigError
        An unknown address scheme (before any connection), refused, unreachable, silent past
        ``timeout``, or not a Dask scheduler (one line).
    """
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        get_backend(scheme)  # "unknown address scheme 'foo' (known schemes: ...)": no peer was asked
    except ValueError as exc:
        raise _fail(address, str(exc)) from None
    if scheme in ("tcp", "tls"):
        try:
            host, port = parse_host_port(loc)
        except ValueError as exc:
            raise _fail(address, str(exc)) from None
        if not 0 < port <= 65535:  # a larger port wraps around in the OS: another port would be reached
            raise _fail(address, f"port {port} is not a TCP port (1..65535)")
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except socket.timeout:
            raise _fail(address, f"no TCP connection in {timeout:g} s") from None
        except OSError as exc:
            raise _fail(address, exc.strerror or str(exc)) from None
    t0 = time.monotonic()

    async def bounded() -> Any:
        return await asyncio.wait_for(_identity(address, timeout), timeout)

    try:
        reply = asyncio.run(bounded())
    except asyncio.TimeoutError:
        raise _fail(address, f"the peer accepted the connection but did not answer as a Dask scheduler "
                             f"in {time.monotonic() - t0:.0f} s") from None
    except OSError as exc:  # the connection itself (refused, reset, closed)
        raise _fail(address, str(exc) or type(exc).__name__) from None
    except Exception as exc:  # noqa: BLE001 - whatever a hostile peer sends is one line
        # (the decoder's own words mislead: frame lengths of 2^60 read as "Unable to allocate 1.31 EiB")
        raise _fail(address, f"the peer's answer is not the Dask protocol ({type(exc).__name__} decoding it), "
                             "so it is not a Dask scheduler") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise _fail(address, f"the peer answered as {kind!r}, not as a Dask scheduler")
    return reply


def _bounded(make: Any, address: str, timeout: float, what: str) -> Any:
    """``make()`` in a thread, given up after ``timeout`` s (a ConfigError), its own errors one too.

    The probe's answer does not promise the next connection one: a scheduler that
    freezes (or a proxy in front of it that stops forwarding) right after it would hang
    ``Client()`` in its handshake for good.
    """
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = make()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    th = threading.Thread(target=run, name="heli-sym-contact", daemon=True)
    th.start()
    th.join(timeout + 1.0)
    if th.is_alive():
        raise _fail(address, f"it answered the first contact, then did not answer {what} in {timeout:g} s")
    exc = box.get("error")
    if isinstance(exc, (OSError, TimeoutError, ValueError)):
        raise _fail(address, str(exc) or type(exc).__name__) from None
    if exc is not None:
        raise exc
    return box["value"]


def open_client(address: str, timeout: float, workers_timeout: float) -> Any:
    """A :class:`distributed.Client` of ``address`` after :func:`probe_scheduler`, with one worker at least.

    Parameters
    ----------
    address : str
        The scheduler's address.
    timeout : float
        Seconds for each contact (:func:`probe_scheduler`, then the Client's own connect).
    workers_timeout : float
        Seconds to wait for the first worker.

    Returns
    -------
    distributed.Client
        Connected; close it (or use it as a context manager).

    Raises
    ------
    ConfigError
        The scheduler cannot be reached, does not answer, or has no worker in ``workers_timeout``.
    """
    from distributed import Client

    probe_scheduler(address, timeout)
    client = _bounded(lambda: Client(address, timeout=f"{timeout:g}s"), address, timeout,
                      "the client's connection")
    try:
        try:
            client.wait_for_workers(1, timeout=min(FIRST_WORKER_QUIET_S, workers_timeout))
        except TimeoutError:  # not silent while waiting for the rest
            if workers_timeout <= FIRST_WORKER_QUIET_S:
                raise
            print(one_line(f"heli-sym: the scheduler at {address} has no worker yet: waiting up to "
                           f"{workers_timeout:g} s for one", None), file=sys.stderr)
            client.wait_for_workers(1, timeout=workers_timeout - FIRST_WORKER_QUIET_S)
    except TimeoutError:
        client.close()
        raise _fail(address, f"no worker joined in {workers_timeout:g} s") from None
    except (OSError, ValueError) as exc:
        client.close()
        raise _fail(address, str(exc) or type(exc).__name__) from None
    return client
