"""HDF5's Fletcher-32 chunk checksum, recomputed without the HDF5 library.

Why: HDF5 checks a chunk's Fletcher-32 checksum when it reads the chunk, but h5py reports only
the top of HDF5's error stack, "filter returned failure during read", which could as well be the
decompressor. To name a checksum mismatch as such (and the rows it spoils), the reader reads the
chunk's stored bytes (``read_direct_chunk``, no filter) and compares the checksum stored in their
last 4 bytes with the one computed here.

Definition: ``H5_checksum_fletcher32`` (HDF5 ``src/H5checksum.c``): the data as big-endian 16-bit
words (an odd last byte as the high byte of a word), two running sums folded into 16 bits
(``(s & 0xffff) + (s >> 16)``) after every 360 words and twice at the end; the checksum is
``sum2 << 16 | sum1``. ``H5Z__filter_fletcher32`` appends it little-endian to the filtered
chunk and, reading, also accepts it with the bytes of each 16-bit half swapped (files of HDF5
before 1.6.3).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import h5py
import numpy as np

from balancectl.log.schema import STATUS_GROUP

_BLOCK = 360  # words between two folds in H5_checksum_fletcher32


def fletcher32(data: bytes) -> int:
    """``H5_checksum_fletcher32(data, len(data))``, exactly (the folds included)."""
    n_words = len(data) // 2
    words = np.frombuffer(data, dtype=">u2", count=n_words).astype(np.int64)
    sum1 = sum2 = 0
    for a in range(0, n_words, _BLOCK):
        w = words[a : a + _BLOCK]
        # Within a block: sum1 grows by each word, sum2 by each intermediate sum1.
        sum2 += len(w) * sum1 + int(np.cumsum(w).sum())
        sum1 += int(w.sum())
        sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
        sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    if len(data) % 2:
        sum1 += data[-1] << 8
        sum2 += sum1
        sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
        sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    sum1 = (sum1 & 0xFFFF) + (sum1 >> 16)
    sum2 = (sum2 & 0xFFFF) + (sum2 >> 16)
    return ((sum2 << 16) | sum1) & 0xFFFFFFFF


def stored_checksum_ok(stored: bytes) -> bool:
    """Whether a chunk as stored (its filtered bytes, then the 4 checksum bytes) is intact."""
    if len(stored) < 4:
        return False
    expected = fletcher32(stored[:-4])
    found = int.from_bytes(stored[-4:], "little")
    swapped = ((expected & 0x00FF00FF) << 8) | ((expected >> 8) & 0x00FF00FF)
    return found in (expected, swapped)


@dataclass(frozen=True)
class BadChunk:
    """A chunk whose stored checksum does not match its stored bytes."""

    first_row: int
    rows: int
    byte_offset: int  # [byte] where its stored bytes start in the file
    size: int  # [byte] stored (filtered) size, checksum included


def has_fletcher32(ds: h5py.Dataset) -> bool:
    return bool(ds.fletcher32)


def bad_chunk(ds: h5py.Dataset) -> BadChunk | None:
    """The first chunk of ``ds`` whose Fletcher-32 checksum fails; None when all pass (or the
    dataset has no checksum). Reads each chunk's stored bytes once."""
    if not has_fletcher32(ds) or ds.chunks is None:
        return None
    for i in range(ds.id.get_num_chunks()):
        info = ds.id.get_chunk_info(i)
        _, stored = ds.id.read_direct_chunk(info.chunk_offset)
        if not stored_checksum_ok(bytes(stored)):
            first = int(info.chunk_offset[0])
            rows = min(ds.chunks[0], ds.shape[0] - first)
            return BadChunk(first, rows, int(info.byte_offset), int(info.size))
    return None


# The static datasets (texts, names, the pushes table, /provenance) are small, variable-length
# strings for the most part: HDF5 keeps those bytes in its global heap, which no HDF5 filter
# covers (a filter sees only the heap references). So the writer stores the sha256 of each one's
# content in this attribute, a fixed-length string kept inside the dataset's object header (which
# HDF5 >= 1.10 checksums itself), and the reader compares.
SHA256_ATTR = "sha256"


def content_sha256(ds: h5py.Dataset) -> str:
    """sha256 (hex) of a dataset's values as read, with its dtype and shape: what
    ``SHA256_ATTR`` holds and what ``reader.dataset_digest`` compares between runs."""
    return hashlib.sha256(_dataset_bytes(ds)).hexdigest()


def seal_static(f: h5py.File) -> None:
    """Store the sha256 of every dataset's content beside it (``SHA256_ATTR``, a fixed-length
    string inside the checksummed object header): the static datasets are variable-length
    strings for the most part, whose bytes no HDF5 filter covers."""
    datasets: list[h5py.Dataset] = []
    f.visititems(lambda _, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
    for ds in datasets:
        ds.attrs[SHA256_ATTR] = np.bytes_(content_sha256(ds))


def _dataset_bytes(ds: h5py.Dataset) -> bytes:
    data = np.asarray(ds[()])
    head = f"{data.dtype.descr}{data.shape}".encode()
    if data.dtype.names is None:
        return head + _array_bytes(data)
    return head + b"".join(_array_bytes(np.asarray(data[name])) for name in data.dtype.names)


def _array_bytes(a: np.ndarray) -> bytes:
    if a.dtype != object:
        return np.ascontiguousarray(a).tobytes()
    parts = []
    for item in a.reshape(-1):
        raw = item if isinstance(item, bytes) else str(item).encode("utf-8")
        parts.append(len(raw).to_bytes(8, "little") + raw)
    return b"".join(parts)


# Attributes (units, descriptions, the run's identity, /status, /metrics) are not datasets: no
# filter covers them, and their variable-length strings live in HDF5's global heap, which HDF5
# does not checksum (a changed byte there reads as another text). So ``close`` stores the sha256
# of a canonical serialisation of every object's attributes (:func:`attrs_sha256`) in this
# attribute of ``/status``, a fixed-length string inside its (compact, checksummed) object
# header, and the reader compares. A log closed before it existed, or never closed (a crash
# log), has none: its attributes are unchecked.
ATTRS_SHA256_ATTR = "attrs_sha256"


def attrs_sha256(f: h5py.File) -> str:
    """sha256 (hex) of every object's attributes but ``/status`` ``attrs_sha256`` itself: the
    objects (the root, then every group and dataset) in the order of their names, each one's
    attributes in the order of theirs, each attribute as its name, stored dtype, shape and
    value (texts as UTF-8, each with its length)."""
    names: list[str] = []
    f.visit(names.append)
    h = hashlib.sha256()
    for name in ["", *sorted(names)]:
        obj = f[name] if name else f
        keys = sorted(obj.attrs.keys())
        if name == STATUS_GROUP:
            keys = [k for k in keys if k != ATTRS_SHA256_ATTR]
        h.update(_framed(f"/{name}".encode()) + len(keys).to_bytes(8, "little"))
        for key in keys:
            stored = obj.attrs.get_id(key)
            head = f"{stored.dtype.str}{stored.shape}".encode()
            h.update(_framed(key.encode()) + _framed(head) + _framed(_value_bytes(obj.attrs[key])))
    return h.hexdigest()


def seal_attrs(f: h5py.File) -> None:
    """Store :func:`attrs_sha256` in ``/status`` ``attrs_sha256``: the last attribute a closed
    (or repaired) log gets."""
    f[STATUS_GROUP].attrs[ATTRS_SHA256_ATTR] = np.bytes_(attrs_sha256(f))


def _framed(raw: bytes) -> bytes:
    return len(raw).to_bytes(8, "little") + raw


def _value_bytes(value: Any) -> bytes:
    if isinstance(value, str):
        return b"U" + value.encode("utf-8")
    if isinstance(value, bytes):
        return b"S" + value
    a = np.asarray(value)
    if a.dtype.names is not None:
        return b"V" + b"".join(_array_bytes(np.asarray(a[n])) for n in a.dtype.names)
    return a.dtype.str.encode() + _array_bytes(a)


__all__ = [
    "ATTRS_SHA256_ATTR",
    "SHA256_ATTR",
    "attrs_sha256",
    "BadChunk",
    "bad_chunk",
    "content_sha256",
    "fletcher32",
    "has_fletcher32",
    "seal_attrs",
    "seal_static",
    "stored_checksum_ok",
]
