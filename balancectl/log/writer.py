"""``LogWriter``: writes one run to ``run.h5`` in blocks, so that a crash leaves a readable log.

Crash safety, and why it is done this way
-----------------------------------------
The requirement: ``kill -9`` of the writing process at any moment leaves a file that h5py opens,
that holds every block flushed so far and whose ``/status`` says ``interrupted``. Measured with
h5py 3.16 / HDF5 2.0 and h5py 3.12 / HDF5 1.14.4:

* A file written with ``libver="latest"`` but without SWMR cannot be opened at all after a kill
  (``file is already open for write (may use <h5clear file> ...)``): its superblock keeps the
  "open for write" flag. ``HDF5_USE_FILE_LOCKING=FALSE`` or ``locking=False`` do not help.
* A file in SWMR-write mode keeps a "SWMR writer" flag instead, and a reader that opens it with
  ``swmr=True`` reads it; SWMR also orders HDF5's own metadata writes and never reuses freed file
  space, so the last consistent state survives a kill in the middle of a write. A non-SWMR file
  (old superblock) survived our kills too, but HDF5 promises nothing there (a metadata cache
  eviction between flushes may overwrite what a flush had made consistent). So: SWMR.

SWMR forbids creating datasets once it is on, and the datasets are created lazily on the first
``append``. Three steps therefore keep the file at ``path`` readable at every moment:

1. ``__init__`` writes the static content (root attributes, ``/scenario``, ``/model``,
   ``/disturbances``, ``/status`` = interrupted) to ``<path>.part``, closes it (clean file) and
   renames it to ``path``.
2. The first ``append`` writes the static content again to ``<path>.part``, creates every time
   series (shape ``(0, ...)``), switches SWMR on and only then renames the file over ``path``.
   A kill before the rename leaves the clean file of step 1 (plus a stale ``.part``).
3. Each flush writes the block to every dataset (``/time`` last), calls ``file.flush()``, *then*
   sets ``/status`` ``t_end`` to the block's last time and flushes again. ``t_end`` is thus a
   commit mark that never runs ahead of the data on disk; the reader truncates every series to
   the rows with ``time <= t_end`` and to their common length.

``tests/test_log_crash.py`` kills a writer of 25 realistic datasets (blocks of 50 rows, so that it
spends most of its time inside HDF5 writes) at five moments, and once right at file creation;
``BALANCECTL_CRASH_KILLS=120`` ran 120 moments on HDF5 2.0 and 30 on HDF5 1.14.4: every log
opened, said ``interrupted``, and held whole blocks with exactly the values written.

One writer per path: the writer holds the path's claim (``claim.py``, a ``flock``'d
``run.h5.lock``) until it is closed, or the runner passes its own (``claim=``), held for the whole
run; readers take a SWMR-flagged log without a live claim for a crash log and repair it.

A full disk: HDF5 cannot recover from a failed write (its close then fails again and again, and
HDF5 2.0 crashed in H5Fflush/H5Fclose). So (1) the static content and the empty datasets are
built in memory (the core driver) and written to ``.part`` by plain Python I/O, where ENOSPC is a
clean OSError; (2) before each block, and before the final ``/status``, the room HDF5 may need
(the raw size of the chunks it rewrites + ``SPACE_MARGIN``) is reserved past the end of the
file (``_reserve``: fallocate keeping the size), and a full disk stops the writer before HDF5
writes anything (``close`` then writes ``/status`` error with the reason, and ``/metrics``);
(3) if an HDF5 write fails anyway (no fallocate), the handle is abandoned (``_abandon``): nothing
more is written through it. The file then holds what HDF5 had written; measured on a 250 kB
tmpfs, HDF5 had already committed the index of the chunk it could not write, so those rows (up
to a chunk) read as NaN and the reader drops them. Each raises one ``LogWriteError`` naming the
file.

Attributes stay attributes, as DESIGN.md says: HDF5 1.14.4 and 2.0 both let a SWMR writer modify
and create attributes (checked: the ``t_end`` float, the status strings, 60 metrics, which moves
them to dense storage). Should an HDF5 build refuse, ``close`` closes the file and writes the
final attributes after reopening it without SWMR.

Write cost (2 cores, realistic 30-dataset rows, block of 500 rows): ``lzf`` + shuffle takes about
half the flush time of ``gzip`` level 1 + shuffle (7.8 ms against 14.4 ms per block) for a file
5 % larger, so the default is ``lzf``. lzf ships with h5py; a reader without h5py (MATLAB, C++)
needs the lzf filter plugin, and ``compression="gzip"`` is there for such users.

Checksums: every time series carries HDF5's Fletcher-32 filter after its compression (a
checksum of each chunk's stored bytes, checked by HDF5 whenever it reads the chunk), and every
static dataset the sha256 of its content in its attribute ``sha256`` (``checksum.py``: those are
variable-length strings for the most part, whose bytes no filter covers); ``close`` stores the
sha256 of every object's attributes last, in ``/status`` ``attrs_sha256`` (their texts live in
HDF5's global heap, unchecked by HDF5). ``RunLog`` checks all three when it opens a log. Their
cost per row: ``log_checksum_us_per_row`` in ``make bench``.

Determinism: nothing random or wall-clock is stored in a dataset (``track_times=False``); only
the ``created_utc`` attribute and wall-clock signals (``control/solve_time``) differ between two
identical runs on one machine and checkout. Block boundaries depend on the wall clock
(``flush_seconds``) but data do not.

Provenance (``provenance.py``): the git dirty flag and diff hash, host name and CPU as root
attributes, and ``/provenance`` (the ``--set`` overrides as given, ``pip freeze``, the diff, the
untracked files, platform, argv), written with the static content; it describes the machine and
the code, so ``dataset_digest`` leaves it out. ``close`` also writes ``metrics.json`` beside the log
(``metrics_json_path``): status, reason, t_end, rows and ``/metrics``, NaN as null.
"""

from __future__ import annotations

import errno
import functools
import json
import math
import os
import platform
import subprocess
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

import balancectl
from balancectl.errors import (
    BalancectlError,
    LogFormatError,
    LogWriteError,
    OutputLocationError,
    UnknownNameError,
    shorten,
)
from balancectl.log import provenance as provenance_module
from balancectl.log import schema
from balancectl.log.checksum import SHA256_ATTR, content_sha256, seal_attrs
from balancectl.log.claim import OutputClaim
from balancectl.log.provenance import Provenance
from balancectl.log.schema import RunStatus, SignalSpec
from balancectl.paths import REPO_ROOT

# SWMR needs the HDF5 1.10 file format at least; a low bound of v110 keeps files readable by
# HDF5 1.10 and later instead of requiring the newest library.
LIBVER = ("v110", "latest")
COMPRESSIONS = ("lzf", "gzip")
GZIP_LEVEL = 1

AttrValue = str | int | float | bool | np.generic

# A flush starts only with this much free space beyond the block's raw bytes, which leaves room
# for HDF5's metadata and the final /status and /metrics when the disk is filling up [byte].
SPACE_MARGIN = 256 * 1024
# ... and the final /status and /metrics get this much (a few kB are written). A block is
# written only with SPACE_MARGIN to spare, so this room is there when a later block is refused.
FINAL_ROOM = 64 * 1024
# What h5py raises when HDF5 cannot write (OSError "Can't write data", RuntimeError from a flush).
_H5_WRITE_ERRORS = (OSError, RuntimeError)
_NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
ABANDON_COPY_LIMIT = 512 * 1024 * 1024  # [byte] see _abandon


class LogWriter:
    """Writes one run log. See the module docstring for the crash-safety design.

    ``signals`` passed to :meth:`append` are keyed by dataset path (``"state/joint_positions"``,
    ``"contacts/l_sole/wrench"``, ``"controller/I_H"``). The first row fixes the set of keys and
    each per-tick shape; standard signals of ``schema.SIGNAL_SPECS`` must have their documented
    shape. ``signal_specs`` gives units and a description for signals outside that table.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        attrs: Mapping[str, AttrValue],
        joint_names: Sequence[str],
        foot_names: Sequence[str],
        scenario_resolved_yaml: str,
        scenario_source_yaml: str,
        urdf: str,
        pushes: Sequence[Mapping[str, Any]],
        block_rows: int = 500,
        flush_seconds: float = 1.0,
        compression: str = "lzf",
        fletcher32: bool = True,
        signal_specs: Mapping[str, SignalSpec] | None = None,
        overrides: Sequence[str] = (),
        provenance: Provenance | None = None,
        claim: OutputClaim | None = None,
    ) -> None:
        """``overrides``: the ``--set KEY=VALUE`` texts of the run, kept in ``/provenance``;
        ``provenance``: given instead of collected now (``provenance.collect(overrides)``)."""
        self.path = Path(path)
        self._part = self.path.with_name(self.path.name + ".part")
        if isinstance(block_rows, bool) or not isinstance(block_rows, int) or block_rows < 1:
            raise BalancectlError(f"block_rows must be a positive integer, got {block_rows!r}")
        if not flush_seconds > 0:
            raise BalancectlError(f"flush_seconds must be positive, got {flush_seconds!r}")
        if compression not in COMPRESSIONS:
            raise BalancectlError(f"unknown compression {compression!r}; use one of {COMPRESSIONS}")
        self._block_rows = block_rows
        self._flush_seconds = float(flush_seconds)
        self._compression = compression
        self._fletcher32 = bool(fletcher32)  # False only to measure its cost (benchmarks/)
        self._joint_names = _check_names("joint_names", joint_names)
        self._foot_names = _check_names("foot_names", foot_names)
        self._texts = {
            schema.SCENARIO_RESOLVED_YAML: _check_text(
                "scenario_resolved_yaml", scenario_resolved_yaml
            ),
            schema.SCENARIO_SOURCE_YAML: _check_text("scenario_source_yaml", scenario_source_yaml),
            schema.MODEL_URDF: _check_text("urdf", urdf),
        }
        self._pushes = _pushes_table(pushes)
        self._root_attrs = _root_attrs(attrs)
        self._provenance = provenance or provenance_module.collect(overrides)
        for key, value in self._provenance.root_attrs().items():
            self._root_attrs[key] = _attr_value("provenance", key, value)
        self._extra_specs = dict(signal_specs or {})
        self._metrics: dict[str, AttrValue] = {}

        self._file: h5py.File | None = None
        self._status: h5py.Group | None = None
        self._series: list[tuple[h5py.Dataset, np.ndarray]] = []  # /time last
        self._buf_items: list[tuple[str, np.ndarray]] = []
        self._vector_rows: list[tuple[str, list[np.ndarray]]] = []  # (key, views of each row)
        self._scalar_bufs: list[tuple[str, np.ndarray]] = []  # (T,) signals
        self._keys: tuple[str, ...] = ()
        self._time_buf = np.empty(block_rows, dtype=np.float64)
        self._n_buf = 0  # rows buffered, not yet written
        self._n_rows = 0  # rows on disk
        self._last_t = -np.inf  # [s] time of the last appended row
        self._t_end = np.nan  # [s] time of the last row on disk
        self._flush_deadline = np.inf
        self._closed = False
        self._failed: LogWriteError | None = None  # writing failed: no more rows
        self._broken = False  # ... inside HDF5: the handle must not write again

        # One writer per path for the whole run (claim.py); a caller (the runner) may hold it.
        self._claim = claim if claim is not None else OutputClaim(self.path)
        self._owns_claim = claim is None
        self._claim.acquire()
        try:
            self._write_static_file(RunStatus.INTERRUPTED.value, schema.REASON_NO_FINAL_STATUS)
        except BaseException:
            self._release()
            raise

    # ------------------------------------------------------------------ rows
    def append(self, t: float, signals: Mapping[str, Any]) -> None:
        """Add one log row at time ``t`` [s]; written to disk every block or ``flush_seconds``."""
        if self._closed:
            raise BalancectlError(f"{self.path}: the log is closed")
        if self._failed is not None:
            raise self._failed
        if not t > self._last_t:  # also rejects NaN
            raise LogFormatError(
                f"{self.path}: time must increase strictly, got t={t!r} after t={self._last_t!r}"
            )
        if self._file is None:
            self._start_series(signals)
        elif len(signals) != len(self._keys):
            raise self._key_error(signals)
        i = self._n_buf
        try:
            # Assigning through a prepared row view costs half of ``buf[i] = value``.
            for key, rows in self._vector_rows:
                rows[i][...] = signals[key]
            for key, buf in self._scalar_bufs:
                buf[i] = signals[key]
        except KeyError:
            raise self._key_error(signals) from None
        except (ValueError, TypeError) as exc:
            raise self._value_error(t, signals, exc) from exc
        self._time_buf[i] = t
        self._last_t = t
        self._n_buf = i + 1
        if self._n_buf == self._block_rows or time.monotonic() >= self._flush_deadline:
            self._flush()

    def written(self, key: str) -> np.ndarray:
        """Every row of signal ``key`` appended so far (flushed first), as read back from the file:
        what the summary metrics are computed from (balancectl.analysis.metrics). A signal never
        appended gives an empty array."""
        self._check_open()
        if self._file is None or self._broken:  # nothing more through a failed HDF5 handle
            return np.empty(0)
        if self._failed is None:
            self._flush()
        return self._file[key][: self._n_rows]

    def set_metrics(self, metrics: Mapping[str, AttrValue]) -> None:
        """Record summary numbers; written as ``/metrics`` attributes by :meth:`close`."""
        self._check_open()
        for key, value in metrics.items():
            self._metrics[key] = _attr_value("metrics", key, value)

    def flush(self) -> None:
        """Write the buffered rows now (normally done every block or ``flush_seconds``)."""
        self._check_open()
        if self._file is not None:
            self._flush()

    def close(self, status: str, reason: str = "") -> None:
        """Write the remaining rows, the final ``/status`` and ``/metrics``; close; then write
        ``metrics.json`` beside the log. Idempotent."""
        if self._closed:
            return
        if status not in schema.STATUSES:
            raise UnknownNameError("status", str(status), schema.STATUSES, where=str(self.path))
        status = RunStatus(status).value
        failed_before = self._failed
        written: tuple[str, str] | None = None  # the final status and reason, once on disk
        try:
            if self._file is None:
                # No time series: rewrite the small static file, atomically.
                if self._failed is None:
                    self._write_static_file(status, reason, self._metrics, final=True)
                    written = (status, reason)
                    return
                try:  # the datasets could not be created: the header says why, if it can
                    self._write_static_file(RunStatus.ERROR.value, str(self._failed), final=True)
                    written = (RunStatus.ERROR.value, str(self._failed))
                except LogWriteError:
                    pass  # the header of __init__ stays (status interrupted)
                return
            if self._failed is None:
                try:
                    self._flush()
                except LogWriteError:
                    pass  # self._failed says why
            if self._failed is not None:
                status = RunStatus.ERROR.value
                if str(self._failed) not in reason:
                    reason = f"{self._failed}; {reason}".rstrip("; ")
            if self._broken:
                # The file on disk holds the last committed block, like after kill -9; writing
                # through this handle again could commit rows that never reached the disk.
                _abandon(self._file)
            else:
                try:
                    self._reserve(0, None, "the final /status", FINAL_ROOM)
                except LogWriteError:
                    # No room for the final /status: the log stays as after kill -9 (its
                    # committed rows, status interrupted); the error says why.
                    self._broken = True
                    _abandon(self._file)
                try:
                    if not self._broken:
                        self._write_final(status, reason)
                        written = (status, reason)
                except _H5_WRITE_ERRORS as exc:
                    self._broken = True
                    _abandon(self._file)
                    self._failed = self._failed or self._write_error(exc, "the final /status")
        finally:
            self._closed = True
            self._file = self._status = None
            self._series = []
            if written is not None:
                try:
                    self._write_metrics_json(*written)
                except OSError:  # a full disk: the log's /metrics hold the same numbers
                    part = self.metrics_json_path
                    part.with_name(part.name + ".part").unlink(missing_ok=True)
            self._release()
        if self._failed is not None and self._failed is not failed_before:
            raise self._failed

    @property
    def metrics_json_path(self) -> Path:
        """Where :meth:`close` writes the metrics as JSON (``schema.METRICS_JSON``)."""
        return metrics_json_path(self.path)

    def _write_metrics_json(self, status: str, reason: str) -> None:
        data = {
            "log": self.path.name,
            "status": status,
            "reason": reason,
            "t_end": self._t_end,
            "rows": self._n_rows,
            "metrics": self._metrics,
        }
        text = json.dumps(_json_safe(data), indent=2, allow_nan=False) + "\n"
        target = self.metrics_json_path
        tmp = target.with_name(target.name + ".part")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, target)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close with ``completed`` (unless closed already), ``error`` or ``interrupted``."""
        if self._closed:
            return
        if exc is None:
            self.close(RunStatus.COMPLETED.value)
        elif isinstance(exc, KeyboardInterrupt):
            self.close(RunStatus.INTERRUPTED.value, schema.REASON_CTRL_C)
        elif isinstance(exc, Exception):
            self.close(RunStatus.ERROR.value, f"{type(exc).__name__}: {exc}")
        else:  # SystemExit, GeneratorExit
            self.close(RunStatus.INTERRUPTED.value, f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------- internals
    def _check_open(self) -> None:
        if self._closed:
            raise BalancectlError(f"{self.path}: the log is closed")

    def _release(self) -> None:
        if self._owns_claim:
            self._claim.release()

    def _write_error(self, exc: BaseException, what: str) -> LogWriteError:
        """The one-line error of a failed write; the caller raises it."""
        code = getattr(exc, "errno", None) or _errno_in(str(exc))
        cause = os.strerror(code) if code else shorten(exc, 200)
        kept = (
            "keeps no rows"
            if not math.isfinite(self._t_end)
            else f"keeps its rows up to t = {self._t_end:.3f} s"
        )
        hint = "free some space or choose another --out" if code in _NO_ROOM else "check the disk"
        return LogWriteError(
            f"{self.path}: writing {what} failed ({cause}); the log {kept}; {hint}"
        )

    def _check_space(
        self, need: int, t: float | None, what: str = "", margin: int | None = None
    ) -> None:
        """Stop when the disk has less than ``need`` + ``margin`` (SPACE_MARGIN) bytes free."""
        margin = SPACE_MARGIN if margin is None else margin
        free = self._free_bytes()
        if free is not None and free < need + margin:
            raise self._disk_full(free, need + margin, t, what)

    def _free_bytes(self) -> int | None:
        try:
            st = os.statvfs(self.path.parent)
        except OSError:
            return None
        return st.f_bavail * st.f_frsize

    def _reserve(
        self, need: int, t: float | None, what: str = "", margin: int | None = None
    ) -> None:
        """Reserve ``need`` + ``margin`` bytes past the end of the open file before HDF5
        writes (``fallocate`` with ``FALLOC_FL_KEEP_SIZE``: disk blocks without a change of
        size, which HDF5 would take for file content): the writes of a flush then land in space
        the file owns,
        and a full disk is found here, race-free, before HDF5 has written anything (after a
        failed write HDF5 may already have committed the index of a chunk it could not write:
        the rows of that chunk were read back as NaN). Without fallocate: the statvfs check."""
        margin = SPACE_MARGIN if margin is None else margin
        fd = self._file.id.get_vfd_handle() if self._file is not None else None
        if not isinstance(fd, int) or fd < 0:
            self._check_space(need, t, what, margin)
            return
        try:
            _fallocate_keep_size(fd, os.fstat(fd).st_size, need + margin)
        except OSError as exc:
            if exc.errno in _NO_ROOM:
                raise self._disk_full(self._free_bytes(), need + margin, t, what) from None
            self._check_space(need, t, what, margin)  # EOPNOTSUPP, EINVAL: no fallocate

    def _disk_full(
        self, free: int | None, need: int, t: float | None, what: str = ""
    ) -> LogWriteError:
        kept = (
            "keeps no rows"
            if not math.isfinite(self._t_end)
            else f"keeps its rows up to t = {self._t_end:.3f} s"
        )
        if what:
            outcome = f"the log {kept} (status interrupted)"
        elif t is None:
            what, outcome = "the log's header", "nothing was written"
        else:
            what, outcome = "the next block", f"the run stopped at t = {t:.3f} s and the log {kept}"
        self._failed = LogWriteError(
            f"{self.path}: the disk is full ({free} bytes free, {what} needs"
            f" {need}); {outcome}; free some space or choose another --out"
        )
        return self._failed

    def _write_static_file(
        self,
        status: str,
        reason: str,
        metrics: Mapping[str, AttrValue] | None = None,
        final: bool = False,
    ) -> None:
        """The static content alone at ``path``, written to ``.part`` and renamed (atomic);
        ``final``: the closed log's, its attributes sealed (``seal_attrs``)."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputLocationError(self.path.parent, exc) from exc
        self._check_space(2 * sum(len(t.encode()) for t in self._texts.values()), None)
        with self._memory_file() as mem:
            self._write_static(mem, status, reason, metrics)
            if final:
                seal_attrs(mem)
            mem.flush()
            image = mem.id.get_file_image()
        self._write_part(image, "the log's header")
        os.replace(self._part, self.path)

    def _memory_file(self) -> h5py.File:
        """An HDF5 file in memory (the core driver without backing store)."""
        return h5py.File(
            f"{self._part}.memory", "w", driver="core", backing_store=False, libver=LIBVER
        )

    def _write_part(self, image: bytes, what: str) -> None:
        """``image`` to ``<path>.part``, synced; LogWriteError (the part removed) on failure."""
        try:
            fd = os.open(self._part, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR):
                raise OutputLocationError(self._part.parent, exc) from exc
            self._failed = self._write_error(exc, what)
            raise self._failed from exc
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        except OSError as exc:
            os.close(fd)
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, what)
            raise self._failed from exc
        os.close(fd)

    def _write_static(
        self,
        f: h5py.File,
        status: str,
        reason: str,
        metrics: Mapping[str, AttrValue] | None = None,
    ) -> None:
        for key, value in self._root_attrs.items():
            f.attrs[key] = value
        g = f.create_group(schema.STATUS_GROUP)
        g.attrs[schema.STATUS_ATTR_STATUS] = status
        g.attrs[schema.STATUS_ATTR_REASON] = reason
        g.attrs[schema.STATUS_ATTR_T_END] = np.float64(self._t_end)
        m = f.create_group(schema.METRICS_GROUP)
        for key, value in (metrics or {}).items():
            m.attrs[key] = value
        str_dt = h5py.string_dtype()
        for path, text in self._texts.items():
            _describe(f.create_dataset(path, data=text, dtype=str_dt), schema.STATIC_SPECS[path])
        for path, names in (
            (schema.MODEL_JOINT_NAMES, self._joint_names),
            (schema.MODEL_FOOT_NAMES, self._foot_names),
        ):
            ds = f.create_dataset(path, data=np.array(names, dtype=object), dtype=str_dt)
            _describe(ds, schema.STATIC_SPECS[path])
        ds = f.create_dataset(schema.DISTURBANCES_PUSHES, data=self._pushes)
        _describe(ds, schema.STATIC_SPECS[schema.DISTURBANCES_PUSHES])
        _write_provenance(f, self._provenance)
        _seal_static(f)

    def _start_series(self, signals: Mapping[str, Any]) -> None:
        """First row: fix keys and shapes, create every dataset, switch SWMR on."""
        self._check_open()
        layout = [self._series_layout(key, value) for key, value in signals.items()]
        # Fletcher-32 after the compression: HDF5 checks each chunk's stored bytes when it reads
        # the chunk, so a changed byte is an error ("damaged log"), never a wrong number.
        filters: dict[str, Any] = {
            "compression": self._compression,
            "shuffle": True,
            "fletcher32": self._fletcher32,
        }
        if self._compression == "gzip":
            filters["compression_opts"] = GZIP_LEVEL
        B = self._block_rows
        # Built in memory, written to .part by plain Python I/O, opened, SWMR on, renamed: a
        # full disk fails a Python write (a clean OSError), never HDF5's own flush or close.
        keys = [key for key, *_ in layout] + [schema.TIME]
        with self._memory_file() as mem:
            self._write_static(mem, RunStatus.INTERRUPTED.value, schema.REASON_NO_FINAL_STATUS)
            for key, shape, dtype, spec in [*layout, ("time", (), np.float64, schema.TIME_SPEC)]:
                ds = mem.create_dataset(
                    key,
                    shape=(0, *shape),
                    maxshape=(None, *shape),
                    chunks=(B, *shape),
                    dtype=dtype,
                    fillvalue=False if dtype is np.bool_ else np.nan,
                    track_times=False,
                    **filters,
                )
                _describe(ds, spec)
            mem.flush()
            image = mem.id.get_file_image()
        self._write_part(image, "the log's datasets")
        try:
            f = h5py.File(self._part, "r+", libver=LIBVER)
        except OSError as exc:
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, "the log's datasets")
            raise self._failed from exc
        try:
            series: list[tuple[h5py.Dataset, np.ndarray]] = []
            buf_items: list[tuple[str, np.ndarray]] = []
            for key, (_, shape, dtype, _) in zip(
                keys, [*layout, ("time", (), np.float64, None)], strict=True
            ):
                buf = self._time_buf if key == "time" else np.zeros((B, *shape), dtype=dtype)
                series.append((f[key], buf))
                if key != "time":
                    buf_items.append((key, buf))
            f.swmr_mode = True
        except _H5_WRITE_ERRORS as exc:
            _abandon(f)
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, "the log's datasets")
            raise self._failed from exc
        except BaseException:
            f.close()
            raise
        os.replace(self._part, self.path)
        self._file = f
        self._status = f[schema.STATUS_GROUP]
        self._series = series
        self._buf_items = buf_items
        self._vector_rows = [(key, list(buf)) for key, buf in buf_items if buf.ndim > 1]
        self._scalar_bufs = [(key, buf) for key, buf in buf_items if buf.ndim == 1]
        self._keys = tuple(signals)
        self._flush_deadline = time.monotonic() + self._flush_seconds

    def _series_layout(self, key: str, value: Any) -> tuple[str, tuple[int, ...], type, SignalSpec]:
        where = f"{self.path}: signal {key!r}"
        parts = key.split("/")
        if not key or key.startswith("/") or "" in parts:
            raise LogFormatError(f"{where}: a signal is a relative dataset path like 'state/x'")
        if key == schema.TIME or parts[0] in schema.STATIC_GROUPS:
            raise LogFormatError(
                f"{where}: the name is reserved (time, and the groups {list(schema.STATIC_GROUPS)})"
            )
        if parts[0] == schema.CONTACTS_GROUP and len(parts) == 3:
            if parts[1] not in self._foot_names:
                raise UnknownNameError("foot", parts[1], self._foot_names, where=where)
        arr = np.asarray(value)
        if arr.dtype.kind == "b":
            dtype: type = np.bool_
        elif arr.dtype.kind in "iuf":
            dtype = np.float64
        else:
            raise LogFormatError(f"{where}: value of dtype {arr.dtype} is not a number or a bool")
        if 0 in arr.shape:
            raise LogFormatError(f"{where}: value has an empty shape {arr.shape}")
        spec = schema.signal_spec(key)
        if spec is not None:
            expected = schema.resolve_shape(spec.shape, len(self._joint_names))
            if arr.shape != expected:
                raise LogFormatError(
                    f"{where}: per-tick shape {arr.shape}, but DESIGN.md says {expected}"
                    f" [{spec.units}]"
                )
            expected_dtype = np.bool_ if spec.dtype == "bool" else np.float64
            if dtype is not expected_dtype:
                raise LogFormatError(f"{where}: value of dtype {arr.dtype}, expected {spec.dtype}")
        else:
            controller = self._root_attrs.get("controller")
            controller = controller if isinstance(controller, str) else None
            extra = self._extra_specs.get(key)
            n = len(self._joint_names)
            declared = (
                schema.controller_shape(key, controller, n)
                if extra is None
                else schema.resolve_shape(extra.shape, n)
            )
            if declared is not None and arr.shape != declared:
                raise LogFormatError(
                    f"{where}: per-tick shape {arr.shape}, but controller {controller} declares "
                    f"{declared} (its settings model's signals)"
                )
            spec = (
                self._extra_specs.get(key)
                or schema.controller_spec(key, arr.shape, arr.dtype.name, controller)
                or SignalSpec(schema.UNSPECIFIED_UNITS, arr.shape, "", arr.dtype.name)
            )
        return key, arr.shape, dtype, spec

    def _flush(self) -> None:
        """Write the buffered rows, flush, then advance the ``t_end`` commit mark and flush.

        Re-running it after an interruption (Ctrl-C between two datasets) redoes the same writes:
        the row counters change only once every dataset holds the block.
        """
        k = self._n_buf
        if self._failed is not None:
            raise self._failed
        if k and self._file is not None and self._status is not None:
            n0 = self._n_rows
            # HDF5 writes every chunk the rows touch whole, at a new place (a partly filled
            # chunk is rewritten by each flush): the raw size of those chunks bounds what
            # lzf/gzip write (within 1 %); SPACE_MARGIN covers the metadata.
            B = self._block_rows
            touched = (n0 + k - 1) // B - n0 // B + 1
            self._reserve(touched * sum(buf.nbytes for _, buf in self._series), self._last_t)
            try:
                for ds, buf in self._series:
                    _write_block(ds, n0, buf[:k])
                self._file.flush()
                t_end = float(self._time_buf[k - 1])
                self._status.attrs[schema.STATUS_ATTR_T_END] = t_end
                self._file.flush()
            except _H5_WRITE_ERRORS as exc:
                self._broken = True
                self._failed = self._write_error(
                    exc, f"the block ending at t = {self._last_t:.3f} s"
                )
                raise self._failed from exc
            self._n_rows, self._n_buf, self._t_end = n0 + k, 0, t_end
        self._flush_deadline = time.monotonic() + self._flush_seconds

    def _write_final(self, status: str, reason: str) -> None:
        if self._file is None or self._status is None:
            raise BalancectlError(f"{self.path}: internal error, the log file is not open")
        try:
            _set_final_attrs(self._status, self._file, status, reason, self._t_end, self._metrics)
        except Exception:  # an HDF5 build that forbids attributes under SWMR
            self._file.close()
            with h5py.File(self.path, "r+", libver=LIBVER) as f:
                _set_final_attrs(
                    f[schema.STATUS_GROUP], f, status, reason, self._t_end, self._metrics
                )
        else:
            self._file.close()

    def _key_error(self, signals: Mapping[str, Any]) -> LogFormatError:
        missing = [k for k in self._keys if k not in signals]
        unexpected = [k for k in signals if k not in self._keys]
        return LogFormatError(
            f"{self.path}: the signals of a row must be those of the first row;"
            f" missing: {missing}, unexpected: {unexpected}"
        )

    def _value_error(self, t: float, signals: Mapping[str, Any], exc: Exception) -> LogFormatError:
        for key, buf in self._buf_items:
            if key not in signals:
                return self._key_error(signals)
            shape = np.shape(signals[key])
            if shape != buf.shape[1:]:
                return LogFormatError(
                    f"{self.path}: signal {key!r} at t={t}: value of shape {shape} does not fit"
                    f" the per-tick shape {buf.shape[1:]} of the first row"
                )
        for key, buf in self._buf_items:
            try:
                np.asarray(signals[key], dtype=buf.dtype)
            except (ValueError, TypeError) as err:
                return LogFormatError(f"{self.path}: signal {key!r} at t={t}: {err}")
        return LogFormatError(f"{self.path}: a signal at t={t} cannot be stored: {exc}")


_FALLOC_FL_KEEP_SIZE = 1  # linux/falloc.h


@functools.lru_cache(maxsize=1)
def _libc_fallocate() -> Any:
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.fallocate
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    fn.restype = ctypes.c_int
    return fn


def _fallocate_keep_size(fd: int, offset: int, length: int) -> None:
    """Linux ``fallocate(fd, FALLOC_FL_KEEP_SIZE, offset, length)``; OSError(EOPNOTSUPP) where
    it does not exist."""
    import ctypes

    fn = _libc_fallocate()
    if fn is None:
        raise OSError(errno.EOPNOTSUPP, "no fallocate")
    if fn(fd, _FALLOC_FL_KEEP_SIZE, offset, length) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def _errno_in(text: str) -> int | None:
    """The ``errno = N`` HDF5 puts in its messages (h5py's OSError often has no errno)."""
    import re

    m = re.search(r"errno = (\d+)", text)
    return int(m.group(1)) if m else None


def _abandon(f: h5py.File) -> None:
    """Close an HDF5 file whose writes failed, without writing anything more to it.

    HDF5 flushes its dirty metadata on close and has no way to drop it; after a failed write
    that flush fails again (h5py then prints "Exception ignored" for every object, and HDF5
    2.0 crashed). So the file descriptor is first pointed at an anonymous memory copy of the
    file: what HDF5 still reads comes from there, what it writes goes there, and the log on disk
    keeps the state of the last completed flush, as after ``kill -9`` (SWMR orders those
    writes, see the module docstring).
    """
    try:
        fd = f.id.get_vfd_handle()
        if isinstance(fd, int) and fd >= 0:
            scratch = os.memfd_create("balancectl-abandoned-log")
            try:
                size = min(os.fstat(fd).st_size, ABANDON_COPY_LIMIT)
                done = 0
                while done < size:
                    chunk = os.pread(fd, min(1 << 20, size - done), done)
                    if not chunk:
                        break
                    os.pwrite(scratch, chunk, done)
                    done += len(chunk)
                os.dup2(scratch, fd)
            finally:
                os.close(scratch)
    except (OSError, AttributeError, RuntimeError, ValueError):
        pass
    try:
        f.close()
    except Exception:  # noqa: BLE001 - nothing more can be done with this handle
        pass


def _write_block(ds: h5py.Dataset, start: int, block: np.ndarray) -> None:
    """Set the extent to ``start + len(block)`` rows and write ``block`` there.

    The low-level calls take a third of the time of ``ds.resize`` + ``ds[a:b] = block``.
    """
    ds.id.set_extent((start + block.shape[0], *block.shape[1:]))
    fspace = ds.id.get_space()
    fspace.select_hyperslab((start,) + (0,) * (block.ndim - 1), block.shape)
    ds.id.write(h5py.h5s.create_simple(block.shape), fspace, block)


def _set_final_attrs(
    status_group: h5py.Group,
    f: h5py.File,
    status: str,
    reason: str,
    t_end: float,
    metrics: Mapping[str, AttrValue],
) -> None:
    m = f[schema.METRICS_GROUP]
    for key, value in metrics.items():
        m.attrs[key] = value
    status_group.attrs[schema.STATUS_ATTR_T_END] = np.float64(t_end)
    status_group.attrs[schema.STATUS_ATTR_REASON] = reason
    status_group.attrs[schema.STATUS_ATTR_STATUS] = status
    seal_attrs(f)
    f.flush()


def _seal_static(f: h5py.File) -> None:
    """Store the sha256 of every dataset's content beside it (``checksum.SHA256_ATTR``, a
    fixed-length string inside the checksummed object header): the static datasets are
    variable-length strings for the most part, whose bytes no HDF5 filter covers."""
    datasets: list[h5py.Dataset] = []
    f.visititems(lambda _, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
    for ds in datasets:
        ds.attrs[SHA256_ATTR] = np.bytes_(content_sha256(ds))


def _describe(ds: h5py.Dataset, spec: SignalSpec) -> None:
    ds.attrs["units"] = spec.units
    ds.attrs["description"] = spec.description


def _check_names(what: str, names: Sequence[str]) -> list[str]:
    names = list(names)
    bad = [n for n in names if not isinstance(n, str) or not n or "/" in n]
    if bad:
        raise LogFormatError(f"{what}: names must be non-empty strings without '/', got {bad}")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise LogFormatError(f"{what}: duplicate names {dupes}")
    return names


def _check_text(what: str, text: str) -> str:
    if not isinstance(text, str):
        raise LogFormatError(f"{what}: expected text (str), got {type(text).__name__}")
    return text


_PUSH_DTYPE = np.dtype(
    [
        ("link", h5py.string_dtype()),
        ("t_start", np.float64),
        ("duration", np.float64),
        ("force", np.float64, (3,)),
        ("point", np.float64, (3,)),
    ]
)


def _pushes_table(pushes: Sequence[Mapping[str, Any]]) -> np.ndarray:
    table = np.zeros(len(pushes), dtype=_PUSH_DTYPE)
    fields = [name for name, _ in schema.PUSH_FIELDS]
    for i, push in enumerate(pushes):
        missing = [k for k in fields if k not in push]
        unexpected = [k for k in push if k not in fields]
        if missing or unexpected:
            raise LogFormatError(
                f"pushes[{i}]: missing keys {missing}, unexpected keys {unexpected}"
            )
        if not isinstance(push["link"], str):
            raise LogFormatError(f"pushes[{i}].link: expected a link name, got {push['link']!r}")
        table[i]["link"] = push["link"]
        for key in ("t_start", "duration"):
            table[i][key] = float(push[key])
        for key in ("force", "point"):
            vec = np.asarray(push[key], dtype=np.float64)
            if vec.shape != (3,):
                raise LogFormatError(
                    f"pushes[{i}].{key}: expected 3 numbers, got shape {vec.shape}"
                )
            table[i][key] = vec
    return table


def _attr_value(where: str, key: str, value: Any) -> AttrValue:
    """An attribute value as stored: text as variable-length UTF-8, numbers as 64-bit."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)):
        return np.int64(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    raise LogFormatError(
        f"{where}[{key!r}] = {value!r}: an attribute must be a str, float, int or bool"
    )


def _root_attrs(attrs: Mapping[str, AttrValue]) -> dict[str, AttrValue]:
    owned = [
        k
        for k in attrs
        if k in (*schema.WRITER_ATTRS, schema.ATTR_GIT_COMMIT, *schema.PROVENANCE_ATTRS)
    ]
    if owned:
        raise LogFormatError(f"attrs: {owned} are written by LogWriter itself; do not pass them")
    missing = [k for k in schema.RUN_ATTRS if k not in attrs]
    if missing:
        raise LogFormatError(f"attrs: missing the run attributes {missing} (DESIGN.md)")
    out: dict[str, AttrValue] = {
        schema.ATTR_FORMAT: schema.FORMAT,
        schema.ATTR_FORMAT_VERSION: np.int64(schema.FORMAT_VERSION),
        schema.ATTR_CREATED_UTC: datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        schema.ATTR_BALANCECTL_VERSION: balancectl.__version__,
        schema.ATTR_PYTHON_VERSION: platform.python_version(),
        schema.ATTR_NUMPY_VERSION: np.__version__,
        schema.ATTR_H5PY_VERSION: h5py.__version__,
        schema.ATTR_HDF5_VERSION: h5py.version.hdf5_version,
    }
    commit = git_commit()
    if commit is not None:
        out[schema.ATTR_GIT_COMMIT] = commit
    for key, value in attrs.items():
        out[key] = _attr_value("attrs", key, value)
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the checkout holding balancectl, or None; never fails."""
    if not (REPO_ROOT / ".git").exists():  # an installed package: not our repository
        return None
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "--verify", "--quiet", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    return commit if out.returncode == 0 and commit else None


def metrics_json_path(log_path: str | os.PathLike[str]) -> Path:
    """``metrics.json`` beside ``run.h5``; ``<stem>.metrics.json`` beside any other log name."""
    path = Path(log_path)
    if path.name == "run.h5":
        return path.with_name(schema.METRICS_JSON)
    return path.with_name(f"{path.stem}.{schema.METRICS_JSON}")


def _json_safe(value: Any) -> Any:
    """Plain JSON values: numpy scalars as Python ones, NaN and infinities as null."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _write_provenance(f: h5py.File, prov: Provenance) -> None:
    """The ``/provenance`` group (see ``provenance.py``)."""
    g = f.create_group(schema.PROVENANCE_GROUP)
    for key, value in prov.host_attrs.items():
        g.attrs[key] = _attr_value("provenance", key, value)
    str_dt = h5py.string_dtype()
    path = schema.PROVENANCE_OVERRIDES
    ds = f.create_dataset(path, data=np.array(prov.overrides, dtype=object), dtype=str_dt)
    _describe(ds, schema.STATIC_SPECS[path])
    path = schema.PROVENANCE_PIP_FREEZE
    ds = f.create_dataset(path, data="\n".join(prov.pip_freeze) + "\n", dtype=str_dt)
    _describe(ds, schema.STATIC_SPECS[path])
    if prov.git is None:
        return
    diff = prov.git.diff if len(prov.git.diff) <= schema.GIT_DIFF_MAX_BYTES else b""
    path = schema.PROVENANCE_GIT_DIFF
    ds = f.create_dataset(path, data=np.frombuffer(diff, dtype=np.uint8), dtype=np.uint8)
    _describe(ds, schema.STATIC_SPECS[path])
    path = schema.PROVENANCE_GIT_UNTRACKED
    ds = f.create_dataset(path, data=np.array(prov.git.untracked, dtype=object), dtype=str_dt)
    _describe(ds, schema.STATIC_SPECS[path])
