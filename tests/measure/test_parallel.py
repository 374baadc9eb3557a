"""Tests of granmix.measure.parallel without mpirun: the serial stand-in, the launch
detection, and the collective logic of Communicator over a scripted fake communicator
(the real two-rank run is tests/measure/test_deposit_mpi.py)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from granmix.core.errors import GranmixError
from granmix.measure import parallel
from granmix.measure.parallel import Communicator, launched_under_mpi, world

LAUNCHER_VARS = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS")


class FakeComm:
    """One rank of a ``size``-rank world whose other ranks contributed ``others``
    (a dict rank -> object) to every allgather/gather; records what is sent."""

    def __init__(self, rank: int, size: int, others: dict[int, Any] | None = None,
                 received: Any = None) -> None:
        self.rank, self.size = rank, size
        self.others = others or {}
        self.received = received
        self.sent: list[tuple[Any, int, int]] = []

    def Get_rank(self) -> int:  # noqa: N802 (mpi4py's name)
        return self.rank

    def Get_size(self) -> int:  # noqa: N802
        return self.size

    def allgather(self, obj: Any) -> list[Any]:
        return [obj if r == self.rank else self.others[r] for r in range(self.size)]

    def gather(self, obj: Any, root: int = 0) -> list[Any] | None:
        return self.allgather(obj) if self.rank == root else None

    def bcast(self, obj: Any, root: int = 0) -> Any:
        return obj if self.rank == root else self.others[root]

    def send(self, obj: Any, dest: int, tag: int) -> None:
        self.sent.append((obj, dest, tag))

    def recv(self, source: int, tag: int) -> Any:
        return self.received


@pytest.fixture
def no_launcher(monkeypatch):
    for v in LAUNCHER_VARS:
        monkeypatch.delenv(v, raising=False)


# --------------------------------------------------------------------------- serial


def test_mpi4py_is_not_needed_to_import_or_run_serially():
    code = ("import sys, os\n"
            "for v in ('OMPI_COMM_WORLD_SIZE', 'PMI_SIZE', 'PMIX_RANK', 'MPI_LOCALNRANKS'):\n"
            "    os.environ.pop(v, None)\n"
            "import granmix, granmix.cli, granmix.measure.dumps, granmix.measure.deposit, granmix.measure.kinematics\n"
            "import granmix.measure.surface, granmix.measure.centroid, granmix.measure.heap_input\n"
            "import granmix.measure.heap_metrics\n"
            "from granmix.measure.parallel import world\n"
            "c = world()\n"
            "print(c.rank, c.size, 'mpi4py' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "1", "False"]


def test_serial_communicator():
    c = Communicator(None)
    assert (c.rank, c.size, c.is_root, c.owns(5)) == (0, 1, True, True)
    assert c.gather(3) == [3] and c.bcast(4) == 4 and c.allreduce_int(7, "max") == 7
    np.testing.assert_array_equal(c.reduce_array(np.array([1, 2]), "min"), [1, 2])
    with pytest.raises(ValueError):
        c.reduce_array(np.array([1.5]), "max")
    with pytest.raises(KeyError):
        c.agree(KeyError("x"))
    c.agree(None)


def test_serial_reduce_array_returns_a_copy_and_checks_the_operation():
    a = np.array([[3, 1], [2, 5]], dtype=np.int64)
    out = Communicator(None).reduce_array(a, "max")
    assert out is not None and out is not a and out.dtype == a.dtype
    np.testing.assert_array_equal(out, a)
    out[0, 0] = 99
    assert a[0, 0] == 3
    with pytest.raises(ValueError, match="'min' or 'max'"):
        Communicator(None).reduce_array(a, "sum")


def test_serial_send_to_root_and_ownership():
    c = Communicator(None)
    assert c.send_to_root({"a": 1}, owner=0) == {"a": 1}
    assert all(c.owns(i) for i in range(5))
    assert c.allreduce_int(np.int64(3), "sum") == 3 and type(c.allreduce_int(np.int64(3), "min")) is int


# --------------------------------------------------------------------------- launch detection


def test_launch_detection(monkeypatch, no_launcher):
    assert not launched_under_mpi()
    for v in LAUNCHER_VARS:
        monkeypatch.setenv(v, "2")
        assert launched_under_mpi()
        monkeypatch.delenv(v)


def test_world_is_serial_without_a_launcher_or_when_asked(monkeypatch, no_launcher):
    assert world().size == 1 and world(False).size == 1
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "4")
    assert world(False).size == 1  # --serial under mpirun


def test_world_under_a_launcher_without_mpi4py(monkeypatch, no_launcher):
    monkeypatch.setitem(sys.modules, "mpi4py", None)  # import mpi4py -> ImportError
    monkeypatch.setenv("PMI_SIZE", "1")
    c = world()  # a single rank: serial, not an error
    assert (c.rank, c.size) == (0, 1)
    monkeypatch.setenv("PMI_SIZE", "3")
    with pytest.raises(GranmixError, match="one of 3 MPI ranks but mpi4py is not installed"):
        world()
    monkeypatch.setenv("PMI_SIZE", "not a number")
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "2")
    with pytest.raises(GranmixError, match="one of 2 MPI ranks"):
        world()


def test_launcher_size(monkeypatch, no_launcher):
    assert parallel._launcher_size() == 1
    monkeypatch.setenv("PMI_SIZE", "5")
    assert parallel._launcher_size() == 5
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "x")  # unreadable: the next variable counts
    assert parallel._launcher_size() == 5


# --------------------------------------------------------------------------- collectives (fake world)


def test_round_robin_ownership_shares_every_item_once():
    comms = [Communicator(FakeComm(r, 3)) for r in range(3)]
    owners = [[c.rank for c in comms if c.owns(i)] for i in range(10)]
    assert owners == [[i % 3] for i in range(10)]
    assert [c.is_root for c in comms] == [True, False, False]


def test_allreduce_int_over_ranks():
    c = Communicator(FakeComm(1, 3, others={0: 4, 2: -2}))
    assert (c.allreduce_int(7, "min"), c.allreduce_int(7, "max"), c.allreduce_int(7, "sum")) == (-2, 7, 9)
    with pytest.raises(ValueError, match="op must be"):
        c.allreduce_int(7, "mean")


def test_gather_bcast_follow_rank_zero():
    root = Communicator(FakeComm(0, 2, others={1: "b"}))
    other = Communicator(FakeComm(1, 2, others={0: "root's"}))
    assert root.gather("a") == ["a", "b"] and other.gather("b") is None
    assert root.bcast("root's") == "root's" and other.bcast(None) == "root's"


def test_send_to_root_moves_the_object_from_its_owner():
    owner = FakeComm(2, 3)
    assert Communicator(owner).send_to_root("last frame", owner=2) is None
    assert owner.sent == [("last frame", 0, 17)]
    root = Communicator(FakeComm(0, 3, received="last frame"))
    assert root.send_to_root(None, owner=2) == "last frame"
    bystander = FakeComm(1, 3)
    assert Communicator(bystander).send_to_root("x", owner=2) is None and bystander.sent == []
    # owner 0: nothing is sent, rank 0 keeps its own object
    zero = FakeComm(0, 3)
    assert Communicator(zero).send_to_root("mine", owner=0) == "mine" and zero.sent == []


def test_agree_raises_on_every_rank_when_one_fails():
    # no failure anywhere: nothing happens
    Communicator(FakeComm(0, 3, others={1: None, 2: None})).agree(None)
    # rank 2 failed: rank 0 learns which rank and why
    healthy = Communicator(FakeComm(0, 3, others={1: None, 2: "DumpFormatError: dump.2: truncated"}))
    with pytest.raises(GranmixError, match=r"rank 2 failed: DumpFormatError: dump.2: truncated"):
        healthy.agree(None)
    # the failing rank re-raises its own exception
    failing = Communicator(FakeComm(2, 3, others={0: None, 1: "ValueError: other"}))
    with pytest.raises(KeyError, match="mine"):
        failing.agree(KeyError("mine"))
    # several failures: the lowest rank is named
    two = Communicator(FakeComm(0, 3, others={1: "OSError: one", 2: "OSError: two"}))
    with pytest.raises(GranmixError, match="rank 1 failed: OSError: one"):
        two.agree(None)


def test_reduce_array_refuses_floats_before_communicating():
    c = Communicator(FakeComm(0, 2, others={1: None}))
    with pytest.raises(ValueError, match="integer arrays"):
        c.reduce_array(np.zeros(3), "min")
