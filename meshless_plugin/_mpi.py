"""Private MPI helpers: collective error raising and small reductions.

Every bad-input check in the package goes through :func:`raise_collectively`, so that all ranks
reach the same decision and none is left waiting in a collective call.
"""

from __future__ import annotations

from typing import Any

from mpi4py import MPI

__all__ = ["raise_collectively", "check_collectively", "world"]

world = MPI.COMM_WORLD


def raise_collectively(comm: Any, message: str | None, exc: type[Exception] = ValueError) -> None:
    """Raise ``exc`` on every rank if any rank passes a non-empty ``message``.

    The message of the lowest rank that has one is raised everywhere (prefixed with its rank when
    the communicator has more than one rank), so the error text does not depend on who sees it.
    """
    comm = comm if comm is not None else world
    flag = 1 if message else 0
    if comm.size == 1:
        if flag:
            raise exc(message)
        return
    if comm.allreduce(flag, op=MPI.MAX) == 0:
        return
    messages = comm.allgather(message)
    for rank, msg in enumerate(messages):
        if msg:
            raise exc(f"[rank {rank}] {msg}" if comm.size > 1 else msg)


def check_collectively(comm: Any, ok: bool, message: str, exc: type[Exception] = ValueError) -> None:
    """Shorthand: raise ``exc(message)`` everywhere unless ``ok`` holds on every rank."""
    raise_collectively(comm, None if ok else message, exc)
