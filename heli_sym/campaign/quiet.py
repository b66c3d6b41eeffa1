"""Dask worker preload: the local workers ignore SIGINT and leave their notes to the client.

A Ctrl-C in a terminal reaches the whole process group: the command and every
worker process of its LocalCluster.  Each worker printed a KeyboardInterrupt
traceback.  The command handles the interrupt (one line, exit 130) and closes
the cluster, which ends the workers; so the workers ignore SIGINT: they start
with it ignored (:func:`heli_sym.campaign.runner.local_cluster` ignores it
while they are spawned, and an ignored signal stays ignored across ``exec``),
and this preload keeps it so in a worker the nanny restarts later.

A note (:func:`heli_sym.progress.note`, once per process) was printed by the
client and by every worker that met the same condition: ``reproduce`` on two
workers with a full compile cache said "compile cache full" two or three times.
A worker sends its notes to the scheduler as events of :data:`NOTE_TOPIC`
instead, and the client (:func:`hear_notes`) prints each once, as its own.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

from heli_sym import progress

__all__ = ["NOTE_TOPIC", "dask_setup", "hear_notes"]

#: The Dask event topic of the workers' notes.
NOTE_TOPIC = "heli-sym-note"


def dask_setup(worker: Any = None) -> None:
    """Ignore SIGINT in this worker process and send its notes to the client (called by dask when the worker starts).

    Parameters
    ----------
    worker : distributed.Worker, optional
        The starting worker: its notes go out as its events.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if worker is not None:
        progress.relay_notes(lambda message: worker.log_event(NOTE_TOPIC, message))


def hear_notes(client: Any, earlier: bool) -> None:
    """Print the notes ``client``'s workers send, each once (:func:`heli_sym.progress.note`), from now on.

    Parameters
    ----------
    client : distributed.Client
    earlier : bool
        Also those sent before (while a new LocalCluster's workers started); not for a
        shared scheduler, which keeps other campaigns' notes too.
    """
    def heard(event: Any) -> None:
        if isinstance(event[1], str):
            progress.note(event[1])

    client.subscribe_topic(NOTE_TOPIC, heard)
    for event in client.get_events(NOTE_TOPIC) if earlier else ():  # a note heard twice is printed once
        heard(event)
