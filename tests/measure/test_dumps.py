"""Tests of granmix.measure.dumps: layout, columns by name, streaming, and every defect."""

from __future__ import annotations

import gzip
import io
from pathlib import Path

import numpy as np
import pytest

from granmix.measure.dumps import Frame, dump_files, read_frames
from granmix.core.errors import DumpFormatError

from tests.synthetic import write_frame


def make_frames(n_frames: int = 3, n: int = 50, seed: int = 0, names=("x", "y", "z", "vx", "vz")):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_frames):
        ids = rng.permutation(n) + 1
        types = rng.integers(1, 3, n)
        cols = {c: rng.normal(size=n) * 10.0 ** rng.integers(-6, 2, n) for c in names}
        out.append((1000 * k, ids, types, cols))
    return out


def write_dump(path: Path, frames, gz: bool = False) -> str:
    buf = io.StringIO()
    for step, ids, types, cols in frames:
        write_frame(buf, step, ids, types, cols)
    text = buf.getvalue()
    if gz:
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return text


def expected(frames):
    """What %g formatting leaves of the values."""
    out = []
    for step, ids, types, cols in frames:
        vals = {c: np.array([float("%g" % v) for v in a]) for c, a in cols.items()}
        out.append((step, ids, types, vals))
    return out


@pytest.mark.parametrize("gz", [False, True])
@pytest.mark.parametrize("chunk", [1024, 1 << 20])
def test_multi_frame_round_trip(tmp_path, gz, chunk):
    frames = make_frames(n_frames=4, n=300)
    path = tmp_path / ("dump.0.liggghts" + (".gz" if gz else ""))
    write_dump(path, frames, gz=gz)
    got = list(read_frames(path, chunk_bytes=chunk))
    assert [f.timestep for f in got] == [0, 1000, 2000, 3000]
    assert [f.index for f in got] == [0, 1, 2, 3]
    for f, (step, ids, types, vals) in zip(got, expected(frames)):
        assert isinstance(f, Frame) and len(f) == ids.size
        assert f.columns == ("id", "type", "x", "y", "z", "vx", "vz")
        np.testing.assert_array_equal(f.ids(), ids)
        np.testing.assert_array_equal(f["type"], types)
        for c, v in vals.items():
            np.testing.assert_array_equal(f[c], v)
        assert f.box.shape == (3, 2)
        assert f.data.flags.f_contiguous


def test_columns_by_name_not_position(tmp_path):
    frames = make_frames(n_frames=1, names=("vz", "radius", "z", "x", "vx"))
    path = tmp_path / "d.liggghts"
    write_dump(path, frames)
    (step, ids, types, vals), = expected(frames)
    f = next(read_frames(path, columns=["x", "z", "id", "radius"]))
    assert f.columns == ("x", "z", "id", "radius")
    np.testing.assert_array_equal(f.data[:, 0], vals["x"])
    np.testing.assert_array_equal(f.data[:, 1], vals["z"])
    np.testing.assert_array_equal(f.data[:, 2], ids)
    np.testing.assert_array_equal(f.data[:, 3], vals["radius"])
    df = f.to_pandas()
    assert list(df.columns) == ["x", "z", "id", "radius"]
    g = next(read_frames(path, columns=["id"], optional_columns=["radius", "omega"]))
    assert g.columns == ("id", "radius")
    with pytest.raises(ValueError, match="optional_columns needs columns"):
        next(read_frames(path, optional_columns=["radius"]))


def test_liggghts_layout_with_and_without_trailing_space(tmp_path):
    base = ("ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n"
            "0 0.1\n0 0.1\n0 0.1\nITEM: ATOMS id type x y z vx vz radius \n")
    rows = "2 2 0.02 0.05 0.05 0 0 0.0015 \n1 1 0.05 0.05 0.05 0.123457 -1.5e-07 0.001 \n"
    p1 = tmp_path / "a.liggghts"
    p1.write_text(base + rows)
    p2 = tmp_path / "b.liggghts"
    p2.write_text(base.replace("radius \n", "radius\n") + rows.replace(" \n", "\n"))
    p3 = tmp_path / "c.liggghts"  # irregular whitespace, as other writers produce
    p3.write_text(base + rows.replace(" ", "   ").replace("   \n", "\t\n"))
    ref = next(read_frames(p1)).data
    assert ref[1].tolist() == [1, 1, 0.05, 0.05, 0.05, 0.123457, -1.5e-07, 0.001]
    for p in (p2, p3):
        np.testing.assert_array_equal(next(read_frames(p)).data, ref)


def test_triclinic_box_and_empty_frame(tmp_path):
    text = ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS xy xz yz pp pp ff\n"
            "0 1 0\n0 2 0\n0 3 0\nITEM: ATOMS id type x z\n"
            "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp ff\n"
            "0 1 0\n0 2 0\n0 3 0\nITEM: ATOMS id type x z\n3 1 0.5 0.25\n")
    p = tmp_path / "t.liggghts"
    p.write_text(text)
    f0, f1 = read_frames(p)
    assert len(f0) == 0 and f0.data.shape == (0, 4)
    assert f1.box[2].tolist() == [0, 3] and f1["z"].tolist() == [0.25]


def test_select_skips_frames_and_keeps_indices(tmp_path):
    frames = make_frames(n_frames=5, n=40)
    p1, p2 = tmp_path / "dump.0.liggghts", tmp_path / "dump.10.liggghts"
    write_dump(p1, frames[:2])
    write_dump(p2, frames[2:])
    got = list(read_frames([p1, p2], select=lambda k: k % 2 == 1))
    assert [f.index for f in got] == [1, 3]
    assert [f.timestep for f in got] == [1000, 3000]
    assert got[1].path == str(p2)


def test_dump_files_sorted_numerically(tmp_path):
    post = tmp_path / "post"
    post.mkdir()
    for s in (1000, 200, 30000):
        (post / f"dump.{s}.liggghts").write_text("")
    (post / "dump.5.liggghts.gz").write_bytes(b"")
    (post / "notes.txt").write_text("")
    assert [p.name for p in dump_files(tmp_path)] == [
        "dump.5.liggghts.gz", "dump.200.liggghts", "dump.1000.liggghts", "dump.30000.liggghts"]
    assert dump_files(tmp_path / "nowhere") == []


def test_streaming_memory_is_bounded(tmp_path):
    """Peak traced memory while reading a multi-frame file stays near one frame."""
    import tracemalloc

    frames = make_frames(n_frames=6, n=20000)
    p = tmp_path / "big.liggghts"
    text = write_dump(p, frames)
    frame_text = len(text) / 6
    frame_array = 20000 * 7 * 8
    tracemalloc.start()
    n = 0
    for f in read_frames(p, chunk_bytes=64 * 1024):
        n += len(f)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n == 6 * 20000
    # The loop variable keeps the previous frame alive while the next one is filled:
    # two frame arrays, plus one chunk of text and pandas' copy of it.  A whole-file
    # read would hold six frames of text.
    assert peak < 2 * frame_array + 16 * 64 * 1024, (peak, frame_text, frame_array)
    assert peak < 3 * min(frame_text, frame_array)


# --------------------------------------------------------------------------- defects


GOOD = ("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n"
        "0 1\n0 1\n0 1\nITEM: ATOMS id type x z vx vz \n"
        "1 1 0.1 0.2 0.3 0.4 \n2 1 0.1 0.2 0.3 0.4 \n3 2 0.1 0.2 0.3 0.4 \n")


def read_all(tmp_path, text, name="dump.100.liggghts", **kw):
    p = tmp_path / name
    if name.endswith(".gz"):
        with gzip.open(p, "wb") as fh:
            fh.write(text if isinstance(text, bytes) else text.encode())
    else:
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p, list(read_frames(p, **kw))


def assert_error(tmp_path, text, line, fragment, **kw):
    with pytest.raises(DumpFormatError) as info:
        read_all(tmp_path, text, **kw)
    msg = str(info.value)
    assert "dump.100.liggghts" in msg, msg
    assert f"line {line}" in msg, msg
    assert fragment in msg, msg
    return msg


def test_good_text_reads(tmp_path):
    _, frames = read_all(tmp_path, GOOD + GOOD.replace("100", "200", 1))
    assert [f.timestep for f in frames] == [100, 200]


@pytest.mark.parametrize("cut", [-1, -4, -12, -22, -30])
def test_truncated_rows(tmp_path, cut):
    text = GOOD[:cut]
    # the first incomplete row: complete lines so far + 1
    assert_error(tmp_path, text, text.count("\n") + 1, "truncated")


def test_truncated_in_header(tmp_path):
    assert_error(tmp_path, GOOD[:GOOD.index("0 1\n0 1")], 6, "truncated")


def test_truncated_second_frame_does_not_spoil_the_first(tmp_path):
    p = tmp_path / "dump.100.liggghts"
    p.write_text(GOOD + GOOD[:-20])
    it = read_frames(p)
    first = next(it)
    assert len(first) == 3
    with pytest.raises(DumpFormatError, match="line 24"):
        next(it)


def test_truncated_gzip_stream(tmp_path):
    p = tmp_path / "dump.100.liggghts.gz"
    raw = gzip.compress((GOOD * 200).encode())
    p.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DumpFormatError, match="dump.100.liggghts.gz"):
        list(read_frames(p))


def test_header_announces_more_rows_than_present(tmp_path):
    text = GOOD.replace("ATOMS\n3", "ATOMS\n4") + GOOD
    assert_error(tmp_path, text, 13, "announces more atoms")


def test_header_announces_fewer_rows_than_present(tmp_path):
    text = GOOD.replace("ATOMS\n3", "ATOMS\n2") + GOOD
    assert_error(tmp_path, text, 12, "more atom rows than its header")


def test_missing_column(tmp_path):
    msg = assert_error(tmp_path, GOOD, 9, "missing", columns=["id", "radius"])
    assert "radius" in msg


@pytest.mark.parametrize("bad,line,frag", [
    ("2 1 0.1 abc 0.3 0.4 ", 11, "not a number"),
    ("2 1 0.1 0.2 0.3 zz ", 11, "not a number"),
    ("2 1 0.1 0.2 0.3 ", 11, "5 fields"),
    ("", 11, "empty line"),
])
def test_bad_rows(tmp_path, bad, line, frag):
    text = GOOD.replace("2 1 0.1 0.2 0.3 0.4 ", bad)
    assert_error(tmp_path, text, line, frag)


def test_extra_fields_named_on_the_whitespace_tolerant_path(tmp_path):
    # With LIGGGHTS' single spaces, a row with extra trailing fields still yields every
    # named column correctly; where spacing is irregular every line is checked.
    text = GOOD.replace("2 1 0.1 0.2 0.3 0.4 ", "2 1 0.1 0.2 0.3 0.4 0.5 0.6 ")
    text = text.replace("3 2 0.1", "3  2 0.1")
    assert_error(tmp_path, text, 11, "8 fields")


def test_bad_numbers_in_header(tmp_path):
    assert_error(tmp_path, GOOD.replace("100", "1e2", 1), 2, "timestep must be an integer")
    assert_error(tmp_path, GOOD.replace("ATOMS\n3", "ATOMS\nthree"), 4, "number of atoms")
    assert_error(tmp_path, GOOD.replace("0 1\n0 1\n0 1", "0 1\n0\n0 1"), 7, "box bounds")
    assert_error(tmp_path, GOOD.replace("ITEM: BOX", "ITEM: BOXES", 1).replace("BOXES", "BOUNDZ"),
                 5, "BOX BOUNDS")
    assert_error(tmp_path, "hello\n" + GOOD, 1, "ITEM: TIMESTEP")


def test_repeated_column_name(tmp_path):
    assert_error(tmp_path, GOOD.replace("vx vz", "vx vx"), 9, "repeats")


def test_errors_are_value_errors_and_missing_file(tmp_path):
    assert issubclass(DumpFormatError, ValueError)
    with pytest.raises(FileNotFoundError):
        list(read_frames(tmp_path / "absent.liggghts"))
