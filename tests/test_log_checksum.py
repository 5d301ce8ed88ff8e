"""Checksums (issue 20, item 2): every dataset the log writer writes is checksummed, and a
changed byte ends any reading command with one line "damaged log: <path>: ... checksum ...",
exit 2, instead of plotting garbage (64 flipped bytes once turned 11,500 torques into values up
to 7e307, and every command exited 0)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import LogFormatError
from balancectl.log import RunLog
from balancectl.log.checksum import SHA256_ATTR, fletcher32, stored_checksum_ok
from balancectl.paths import REPO_ROOT
from tests.test_log_writer import URDF, write_rows

LIMIT = 60  # [s] of one subprocess
CLI = [sys.executable, "-m", "balancectl.cli"]
ROWS, BLOCK = 1200, 100


def fletcher32_reference(data: bytes) -> int:
    """HDF5's ``H5_checksum_fletcher32`` (src/H5checksum.c) line by line, word by word."""
    n = len(data) // 2
    sum1 = sum2 = 0
    i = 0
    while n:
        tlen = min(n, 360)
        n -= tlen
        for _ in range(tlen):
            sum1 += (data[i] << 8) | data[i + 1]
            i += 2
            sum2 += sum1
        sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
        sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    if len(data) % 2:
        sum1 += data[i] << 8
        sum2 += sum1
        sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
        sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
    sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    return (sum2 << 16) | sum1


def test_fletcher32_is_hdf5s(tmp_path: Path, rng: np.random.Generator) -> None:
    """The vectorised checksum equals the word-by-word transcription of HDF5's C code (lengths
    around the 360-word fold, odd lengths, all-0xff bytes where the folds saturate), and the
    checksum HDF5 stored after every chunk of a log is the one computed from the chunk's bytes."""
    for n in (0, 1, 2, 3, 719, 720, 721, 722, 7201, 20001):
        for data in (rng.integers(0, 256, n, dtype=np.uint8).tobytes(), b"\xff" * n):
            assert fletcher32(data) == fletcher32_reference(data), n
    path = tmp_path / "run.h5"
    write_rows(path, ROWS, block_rows=BLOCK)
    checked = 0
    with h5py.File(path, "r") as f:
        for key in ("time", "control/joint_torques", "contacts/l_sole/in_contact"):
            ds = f[key]
            for i in range(ds.id.get_num_chunks()):
                _, stored = ds.id.read_direct_chunk(ds.id.get_chunk_info(i).chunk_offset)
                assert stored_checksum_ok(bytes(stored)), (key, i)
                spoiled = bytearray(stored)
                spoiled[len(spoiled) // 2] ^= 0x10
                assert not stored_checksum_ok(bytes(spoiled)), (key, i)
                checked += 1
    assert checked == 3 * ROWS // BLOCK


@pytest.mark.parametrize("compression", ["lzf", "gzip"])
def test_every_dataset_the_writer_writes_is_checksummed(tmp_path: Path, compression: str) -> None:
    """Each time series is chunked with Fletcher-32 after its compression; each static dataset
    carries the sha256 of its content; nothing is left without one of the two."""
    path = tmp_path / "run.h5"
    write_rows(path, 250, block_rows=BLOCK, compression=compression)
    datasets: dict[str, h5py.Dataset] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: datasets.update({n: o}) if isinstance(o, h5py.Dataset) else None)
        assert len(datasets) > 30
        for name, ds in datasets.items():
            if ds.chunks is not None:
                assert ds.fletcher32 and ds.compression == compression, name
                assert SHA256_ATTR not in ds.attrs, name
                plist = ds.id.get_create_plist()
                names = [plist.get_filter(i)[3] for i in range(plist.get_nfilters())]
                assert names[-1] == b"fletcher32", names  # over the stored (compressed) bytes
            else:
                assert len(ds.attrs[SHA256_ATTR]) == 64, name


def flip(path: Path, key: str, n: int = 64, chunk: int = 5) -> None:
    """Invert ``n`` bytes in the middle of the stored bytes of a chunk of ``key``."""
    with h5py.File(path, "r") as f:
        info = f[key].id.get_chunk_info(chunk)
    assert info.size >= n
    start = info.byte_offset + info.size // 2 - n // 2
    with open(path, "r+b") as fh:
        fh.seek(start)
        raw = fh.read(n)
        fh.seek(start)
        fh.write(bytes(b ^ 0xFF for b in raw))


def cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, *map(str, args)], capture_output=True, text=True, timeout=LIMIT, cwd=REPO_ROOT
    )


def test_plot_compare_export_of_a_log_with_64_flipped_bytes_exit_2(tmp_path: Path) -> None:
    """The acceptance case: 64 bytes flipped inside a chunk of ``control/joint_torques``;
    ``plot``, ``compare``, ``export`` (csv, rlv), ``render`` and ``log repair`` each end with
    one line "damaged log: <path>: ... checksum mismatch", exit 2, and leave no output (nor a
    ``.part``)."""
    good, bad = tmp_path / "good.h5", tmp_path / "bad.h5"
    write_rows(good, ROWS, block_rows=BLOCK)
    write_rows(bad, ROWS, block_rows=BLOCK)
    flip(bad, "control/joint_torques")
    with h5py.File(bad, "r") as f:  # what the checksum catches: HDF5 refuses the chunk
        with pytest.raises(OSError):
            f["control/joint_torques"][()]
    out = tmp_path / "out"
    commands = {
        "plot": ("plot", bad, "--out", out / "plots"),
        "compare": ("compare", good, bad, "--out", out / "compare"),
        "export csv": ("export", bad, "--format", "csv", "--out", out / "x.csv"),
        "export rlv": ("export", bad, "--format", "rlv", "--out", out / "x.mat"),
        "render": ("render", bad, "--out", out / "r.gif"),
        "log repair": ("log", "repair", bad),
    }
    for what, args in commands.items():
        proc = cli(*args)
        assert proc.returncode == 2, (what, proc.stderr)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and "Traceback" not in proc.stderr, (what, proc.stderr)
        assert f"damaged log: {bad}: /control/joint_torques rows 500-599: Fletcher-32" in lines[0]
        assert "checksum mismatch" in lines[0]
    left = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert left == [], left


def test_a_flip_in_a_series_no_command_reads_fails_at_open(tmp_path: Path) -> None:
    """RunLog reads every dataset once when it opens, so a changed byte in a series the command
    would never read (``controller/I_H`` for ``plot``) is an error too, naming its rows."""
    path = tmp_path / "run.h5"
    write_rows(path, ROWS, block_rows=BLOCK)
    flip(path, "controller/I_H", n=8, chunk=11)
    with pytest.raises(LogFormatError) as err:
        RunLog(path)
    assert str(err.value).startswith(f"damaged log: {path}: /controller/I_H rows 1100-1199: ")
    assert "Fletcher-32 checksum mismatch" in str(err.value)
    with RunLog(path, verify=False) as log:  # the other series read as written
        assert log["control/joint_torques"].shape == (ROWS, 7)


def test_a_log_verified_once_is_verified_again_when_its_file_changed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The reader verifies a log once per process while its file stays the same (the demo's
    sections read each log several times): the second open of an unchanged log reads no dataset
    again; a byte changed after that (however soon: the file's status-change time moves) is
    found at the next open."""
    import time

    from balancectl.log import reader

    path = tmp_path / "run.h5"
    write_rows(path, ROWS, block_rows=BLOCK)
    time.sleep(reader.VERIFIED_AGE_NS / 1e9 + 0.05)  # the log settled before its verification
    calls: list[Path] = []
    real = reader.verify_datasets
    monkeypatch.setattr(reader, "verify_datasets", lambda f, p: calls.append(p) or real(f, p))
    for _ in range(3):
        with RunLog(path) as log:
            assert log["control/joint_torques"].shape == (ROWS, 7)
    assert calls == [path]
    flip(path, "controller/I_H", n=8, chunk=11)
    with pytest.raises(LogFormatError, match="Fletcher-32 checksum mismatch"):
        RunLog(path)
    assert calls == [path, path]


def test_a_changed_byte_in_a_static_text_is_a_checksum_error(tmp_path: Path) -> None:
    """One bit of the URDF text (HDF5's global heap: no filter covers it) changed: the sha256
    the writer stored beside it no longer matches, and RunLog refuses the log."""
    path = tmp_path / "run.h5"
    write_rows(path, 10)
    raw = bytearray(path.read_bytes())
    at = raw.find(URDF.encode())
    assert at > 0 and raw.count(URDF.encode()) == 1
    raw[at + URDF.index("root_link")] ^= 0x01  # root_link -> soot_link
    path.write_bytes(bytes(raw))
    with h5py.File(path, "r") as f:  # HDF5 itself reads the changed text without complaint
        assert "soot_link" in f["model/urdf"].asstr()[()]
    with pytest.raises(LogFormatError, match=rf"damaged log: {path}: /model/urdf: sha256 checksum"):
        RunLog(path)


def test_a_changed_byte_in_an_attribute_is_a_checksum_error(tmp_path: Path) -> None:
    """One byte of a dataset's description attribute (a variable-length string in HDF5's global
    heap, which no HDF5 checksum covers) changed: the sha256 of the attributes that close stored
    no longer matches, and every reading command ends with one line, exit 2."""
    from balancectl.log.schema import SIGNAL_SPECS

    path = tmp_path / "run.h5"
    write_rows(path, 10)
    text = SIGNAL_SPECS["control/joint_torques"].description.encode()
    raw = bytearray(path.read_bytes())
    at = raw.find(text)
    assert at > 0 and raw.count(text) == 1
    raw[at] ^= 0x01  # joint torques -> koint torques
    path.write_bytes(bytes(raw))
    with h5py.File(path, "r") as f:  # HDF5 itself reads the changed text without complaint
        assert f["control/joint_torques"].attrs["description"].startswith("k")
    with pytest.raises(LogFormatError, match=rf"damaged log: {path}: attributes: sha256 checksum"):
        RunLog(path)
    for args in (("log", "info", path), ("plot", path, "--out", tmp_path / "plots")):
        proc = cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert len(lines) == 1, proc.stderr
        assert f"damaged log: {path}: attributes: sha256 checksum mismatch" in lines[0]
    assert not (tmp_path / "plots").exists() or not any((tmp_path / "plots").iterdir())


def test_the_attributes_checksum_covers_every_attribute_and_old_logs_open(tmp_path: Path) -> None:
    """Changing, adding or removing any attribute anywhere (root, /status, /metrics, a
    dataset) changes the checksum; a log without it (closed before it existed) opens and
    ``log info`` says "attributes unchecked", a new one "attributes checked"."""
    from balancectl.log.checksum import ATTRS_SHA256_ATTR, attrs_sha256

    path = tmp_path / "run.h5"
    write_rows(path, 10)
    with h5py.File(path, "r") as f:
        sealed = f["status"].attrs[ATTRS_SHA256_ATTR].decode()
        assert attrs_sha256(f) == sealed
    edits = [
        ("", "robot", "talos"),
        ("status", "reason", "x"),
        ("metrics", "com_rms_error", 0.0126),
        ("time", "units", "ms"),
        ("model/urdf", "extra", 1),
    ]
    for obj, key, value in edits:
        copy = tmp_path / f"edit-{obj.replace('/', '-')}-{key}.h5"
        copy.write_bytes(path.read_bytes())
        with h5py.File(copy, "r+") as f:
            f[obj or "/"].attrs[key] = value
            assert attrs_sha256(f) != sealed, (obj, key)
            del f[obj or "/"].attrs[key]
            if key != "extra":
                assert attrs_sha256(f) != sealed, (obj, key)  # removed
    proc = cli("log", "info", path)
    assert proc.returncode == 0 and "attributes checked (sha256)" in proc.stdout, proc.stderr
    with h5py.File(path, "r+") as f:  # as a log closed before the attributes' sha256
        del f["status"].attrs[ATTRS_SHA256_ATTR]
    with RunLog(path) as log:
        assert not log.attrs_checked and len(log) == 10
    proc = cli("log", "info", path)
    assert proc.returncode == 0, proc.stderr
    assert "attributes unchecked" in proc.stdout
