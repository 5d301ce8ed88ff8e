"""The HDF5 superblock, read (and its status flags cleared) without the HDF5 library.

Why: HDF5 checks a file's size against the end-of-file address its superblock stores, but it
skips that check in SWMR-read mode (a SWMR writer may have grown the file past what a reader
sees), and reading a truncated file then parses zeros past the real end: it can loop for good
(``balancectl plot`` on a copy cut to 1-5 % waited 590 s inside ``attrs.__getitem__``). So the
reader compares the two numbers itself, before h5py touches the file.

Layout (HDF5 File Format Specification 3.0, section II.A "Disk Format: Level 0A - Format
Signature and Superblock"): the signature ``\\x89HDF\\r\\n\\x1a\\n`` at byte 0, 512, 1024, ...
(after a user block); superblock versions 0 and 1 hold base address, free-space address, end-of-file
address, driver block address after 24 (version 0) or 28 (version 1) bytes; versions 2 and 3 hold
at byte 11 the file consistency flags (bit 0: open for writing, bit 2: open for SWMR writing),
then base, extension, end-of-file and root object header addresses, then a Jenkins lookup3
checksum of everything before it.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

SIGNATURE = b"\x89HDF\r\n\x1a\n"
FLAG_WRITE = 0x01  # the file is open for writing (HDF5 >= 1.10, superblock version 3)
FLAG_SWMR_WRITE = 0x04  # ... for SWMR writing
_UNDEFINED = (1 << 64) - 1


class SuperblockError(ValueError):
    """The file has no readable HDF5 superblock (message without the file name)."""


@dataclass(frozen=True)
class Superblock:
    offset: int  # [byte] where the signature is (the user block's size)
    version: int
    size_of_offsets: int  # [byte]
    base_address: int  # [byte] absolute
    eof_address: int  # [byte] where the file must end, at least (see ``end``)
    flags: int  # file consistency flags (0 for versions 0 and 1)
    flags_at: int | None  # [byte] absolute position of the flags byte (versions 2, 3)

    @property
    def end(self) -> int:
        """[byte] The size the file must have at least. HDF5 compares the stored end-of-file
        address with the file size as it is (``H5F__super_read``: ``eof + base_addr <
        stored_eof``, its eof being relative to the base): with a 512-byte user block, a file
        of 10560 bytes stores 10560 and base address 512."""
        return self.eof_address

    @property
    def open_for_write(self) -> bool:
        """The flags a writer sets when it opens the file and clears when it closes it."""
        return bool(self.flags & (FLAG_WRITE | FLAG_SWMR_WRITE))


def read_superblock(path: str | os.PathLike[str]) -> Superblock:
    """The superblock of the HDF5 file at ``path``; SuperblockError if there is none."""
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        offset = 0
        while offset + len(SIGNATURE) <= size:
            fh.seek(offset)
            if fh.read(len(SIGNATURE)) == SIGNATURE:
                return _parse(fh.read(96), offset, size)
            offset = 512 if offset == 0 else 2 * offset
    raise SuperblockError("not an HDF5 file (no HDF5 signature)")


def _parse(raw: bytes, offset: int, size: int) -> Superblock:
    head = SIGNATURE + raw  # bytes from the signature on
    if len(head) < 9:
        raise SuperblockError("truncated inside its HDF5 superblock")
    version = head[8]
    if version in (0, 1):
        if len(head) < 16:
            raise SuperblockError("truncated inside its HDF5 superblock")
        o = head[13]
        start = 24 if version == 0 else 28
        flags, flags_at = 0, None
        eof_field = start + 2 * o
    elif version in (2, 3):
        o = head[9]
        flags, flags_at = head[11], offset + 11
        start = 12
        eof_field = start + 2 * o
    else:
        raise SuperblockError(f"unknown HDF5 superblock version {version}")
    if o not in (2, 4, 8):
        raise SuperblockError(f"HDF5 superblock with {o}-byte addresses")
    if len(head) < eof_field + o:
        raise SuperblockError("truncated inside its HDF5 superblock")
    fmt = {2: "<H", 4: "<I", 8: "<Q"}[o]
    base = struct.unpack_from(fmt, head, start)[0]
    eof = struct.unpack_from(fmt, head, eof_field)[0]
    if version in (2, 3):
        n = start + 4 * o
        if len(head) < n + 4:
            raise SuperblockError("truncated inside its HDF5 superblock")
        stored = struct.unpack_from("<I", head, n)[0]
        if lookup3(head[:n]) != stored:
            raise SuperblockError("HDF5 superblock checksum mismatch (the file is damaged)")
    if base == _UNDEFINED or eof == _UNDEFINED:
        raise SuperblockError("HDF5 superblock without an end-of-file address")
    return Superblock(offset, version, o, base, eof, flags, flags_at)


def check_complete(path: str | os.PathLike[str]) -> Superblock:
    """The superblock, after checking that the file is as long as the superblock says.

    Raises SuperblockError "truncated: N bytes, but its HDF5 superblock says it ends at M".
    """
    sb = read_superblock(path)
    size = os.stat(path).st_size
    if size < sb.end:
        raise SuperblockError(
            f"truncated: the file has {size} bytes, but its HDF5 superblock says it ends at"
            f" {sb.end} bytes; copy the complete file again"
        )
    return sb


def clear_write_flags(path: str | os.PathLike[str]) -> bool:
    """Clear the "open for (SWMR) writing" flags a killed writer left; ``h5clear -s`` in Python.

    Rewrites the flags byte and the superblock checksum in place; returns False when there was
    nothing to clear. The caller makes sure no writer is alive (see ``claim.py``).
    """
    sb = read_superblock(path)
    if not sb.open_for_write or sb.flags_at is None:
        return False
    rewrite_superblock(path, flags=0)
    return True


def rewrite_superblock(
    path: str | os.PathLike[str], *, flags: int | None = None, eof_address: int | None = None
) -> Superblock:
    """Set the file consistency flags and/or the stored end-of-file (end-of-allocation)
    address, recomputing the superblock checksum (versions 2, 3); returns the new superblock.

    ``h5clear -s --increment=0`` does both for a killed SWMR writer's file: HDF5 may have
    written objects past the end of allocation its superblock last recorded (the superblock is
    metadata, flushed after the raw data it accounts for), and then refuses every address
    beyond it ("addr overflow"). The file is rewritten in place and synced; a caller that must
    keep the original works on a copy.
    """
    sb = read_superblock(path)
    o = sb.size_of_offsets
    fmt = {2: "<H", 4: "<I", 8: "<Q"}[o]
    if flags is not None and sb.flags_at is None:
        raise SuperblockError(f"HDF5 superblock version {sb.version} has no consistency flags")
    if eof_address is not None and not 0 <= eof_address < 1 << (8 * o):
        raise SuperblockError(f"end-of-file address {eof_address} does not fit {o} bytes")
    if sb.version in (2, 3):
        eof_field, n = 12 + 2 * o, 12 + 4 * o
    else:
        eof_field, n = (24 if sb.version == 0 else 28) + 2 * o, 0
    with open(path, "r+b") as fh:
        fh.seek(sb.offset)
        head = bytearray(fh.read(max(n, eof_field + o)))
        if flags is not None:
            head[11] = flags & 0xFF
        if eof_address is not None:
            struct.pack_into(fmt, head, eof_field, eof_address)
        if n:
            head = head[:n] + struct.pack("<I", lookup3(bytes(head[:n])))
        fh.seek(sb.offset)
        fh.write(bytes(head))
        fh.flush()
        os.fsync(fh.fileno())
    return read_superblock(path)


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & 0xFFFFFFFF


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle``, as HDF5's ``H5_checksum_lookup3`` computes it."""
    M = 0xFFFFFFFF
    n = len(data)
    a = b = c = (0xDEADBEEF + n + initval) & M
    i = 0
    while n - i > 12:
        a = (a + int.from_bytes(data[i : i + 4], "little")) & M
        b = (b + int.from_bytes(data[i + 4 : i + 8], "little")) & M
        c = (c + int.from_bytes(data[i + 8 : i + 12], "little")) & M
        a = (a - c) & M ^ _rot(c, 4)
        c = (c + b) & M
        b = (b - a) & M ^ _rot(a, 6)
        a = (a + c) & M
        c = (c - b) & M ^ _rot(b, 8)
        b = (b + a) & M
        a = (a - c) & M ^ _rot(c, 16)
        c = (c + b) & M
        b = (b - a) & M ^ _rot(a, 19)
        a = (a + c) & M
        c = (c - b) & M ^ _rot(b, 4)
        b = (b + a) & M
        i += 12
    if n - i == 0:
        return c
    tail = data[i:] + bytes(12 - (n - i))
    a = (a + int.from_bytes(tail[0:4], "little")) & M
    b = (b + int.from_bytes(tail[4:8], "little")) & M
    c = (c + int.from_bytes(tail[8:12], "little")) & M
    c = (c ^ b) - _rot(b, 14) & M
    a = (a ^ c) - _rot(c, 11) & M
    b = (b ^ a) - _rot(a, 25) & M
    c = (c ^ b) - _rot(b, 16) & M
    a = (a ^ c) - _rot(c, 4) & M
    b = (b ^ a) - _rot(a, 14) & M
    c = (c ^ b) - _rot(b, 24) & M
    return c


__all__ = [
    "Superblock",
    "SuperblockError",
    "check_complete",
    "clear_write_flags",
    "lookup3",
    "read_superblock",
    "rewrite_superblock",
]
