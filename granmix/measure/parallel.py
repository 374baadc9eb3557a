"""MPI helpers with a serial fallback.

``granmix analyse`` may be launched under ``mpirun -n K``: every rank runs the same
command, reads its share of the frames and the results are reduced on rank 0.
Without MPI the same code runs on one "rank".  mpi4py is imported only when a launch
under MPI is detected (or requested), so importing granmix never needs it.

Reductions are chosen so that the parallel result is bit-for-bit the serial one:
integer min/max are exact and order-free, and floating-point results are gathered to
rank 0 and combined there in frame order, exactly as the serial code combines them.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from granmix.core.errors import GranmixError

__all__ = ["Communicator", "world", "launched_under_mpi"]

#: Environment variables set by MPI launchers (Open MPI, MPICH/Hydra, PMIx, SLURM srun).
_LAUNCHER_VARS = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS")


def launched_under_mpi() -> bool:
    """True when the process looks like one rank of an MPI launch."""
    return any(v in os.environ for v in _LAUNCHER_VARS)


class Communicator:
    """A thin wrapper over an mpi4py communicator, or a serial stand-in.

    Parameters
    ----------
    comm : mpi4py.MPI.Comm or None
        The communicator; None gives the serial stand-in (rank 0 of 1).
    """

    def __init__(self, comm: Any = None) -> None:
        self._comm = comm
        self.rank: int = 0 if comm is None else int(comm.Get_rank())
        self.size: int = 1 if comm is None else int(comm.Get_size())

    @property
    def is_root(self) -> bool:
        """True on rank 0."""
        return self.rank == 0

    def owns(self, index: int) -> bool:
        """Round-robin ownership: does this rank handle item ``index``?"""
        return index % self.size == self.rank

    def gather(self, obj: Any) -> list[Any] | None:
        """Gather one picklable object per rank to rank 0 (rank order); None elsewhere."""
        if self._comm is None:
            return [obj]
        return self._comm.gather(obj, root=0)  # type: ignore[no-any-return]

    def bcast(self, obj: Any) -> Any:
        """Broadcast an object from rank 0."""
        if self._comm is None:
            return obj
        return self._comm.bcast(obj, root=0)

    def allreduce_int(self, value: int, op: str) -> int:
        """Reduce an integer over ranks with ``op`` in {"min", "max", "sum"}."""
        if self._comm is None:
            return int(value)
        if op not in ("min", "max", "sum"):
            raise ValueError(f"op must be 'min', 'max' or 'sum', got {op!r}")
        values = [int(v) for v in self._comm.allgather(int(value))]
        if op == "min":
            return min(values)
        return max(values) if op == "max" else sum(values)

    def reduce_array(self, array: np.ndarray, op: str) -> np.ndarray | None:
        """Element-wise min or max of an integer array over ranks, on rank 0.

        Parameters
        ----------
        array : ndarray of integers
            The same shape on every rank.
        op : {"min", "max"}
            Both are exact and independent of the reduction order.

        Returns
        -------
        ndarray or None
            The reduced array on rank 0, None elsewhere.
        """
        if op not in ("min", "max"):
            raise ValueError(f"op must be 'min' or 'max', got {op!r}")
        if not np.issubdtype(array.dtype, np.integer):
            raise ValueError(f"reduce_array is for integer arrays (exact); got dtype {array.dtype}")
        if self._comm is None:
            return array.copy()
        from mpi4py import MPI

        send = np.ascontiguousarray(array)
        recv = np.empty_like(send) if self.is_root else None
        self._comm.Reduce(send, recv, op=MPI.MIN if op == "min" else MPI.MAX, root=0)
        return recv

    def send_to_root(self, obj: Any, owner: int) -> Any:
        """Move an object from rank ``owner`` to rank 0; returns it on rank 0, None elsewhere."""
        if self._comm is None or owner == 0:
            return obj if self.is_root else None
        if self.rank == owner:
            self._comm.send(obj, dest=0, tag=17)
            return None
        if self.is_root:
            return self._comm.recv(source=owner, tag=17)
        return None

    def agree(self, error: BaseException | None) -> None:
        """Collective error check: if any rank failed, raise on every rank.

        Each rank passes the exception it caught (or None).  If any is not None, every
        rank raises: the failing rank re-raises its own error, the others raise a
        GranmixError naming the first failing rank and its message, so no rank is
        left waiting in a later collective call.
        """
        if self._comm is None:
            if error is not None:
                raise error
            return
        messages = self._comm.allgather(None if error is None else f"{type(error).__name__}: {error}")
        failed = [(r, m) for r, m in enumerate(messages) if m is not None]
        if not failed:
            return
        if error is not None:
            raise error
        rank, message = failed[0]
        raise GranmixError(f"rank {rank} failed: {message}")


def _launcher_size() -> int:
    for var in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"):
        try:
            return int(os.environ[var])
        except (KeyError, ValueError):
            continue
    return 1


def world(use_mpi: bool | None = None) -> Communicator:
    """Return the world communicator, or the serial stand-in.

    Parameters
    ----------
    use_mpi : bool, optional
        True: import mpi4py and use COMM_WORLD (ImportError if it is missing).
        False: serial.  None (default): use MPI only when launched under an MPI
        launcher and mpi4py is importable.
    """
    if use_mpi is None:
        use_mpi = launched_under_mpi()
        if use_mpi:
            try:
                import mpi4py  # noqa: F401
            except ImportError:
                size = _launcher_size()
                if size > 1:
                    raise GranmixError(
                        f"launched as one of {size} MPI ranks but mpi4py is not installed; "
                        f"install granmix[mpi] or run without mpirun") from None
                return Communicator(None)
    if not use_mpi:
        return Communicator(None)
    from mpi4py import MPI

    return Communicator(MPI.COMM_WORLD)
