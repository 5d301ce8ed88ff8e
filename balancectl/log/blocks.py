"""The rows of a log between two flushes (``writer.py``): one buffer of ``block_rows`` rows per
time series, and a block written to every dataset, ``/time`` last (the crash-safety order of
``writer.py``'s module docstring: the ``t_end`` commit mark is set only once every dataset holds
the block)."""

from __future__ import annotations

from collections.abc import Sequence

import h5py
import numpy as np

from balancectl.log import schema
from balancectl.log.layout import SeriesLayout

Series = list[tuple[h5py.Dataset, np.ndarray]]  # (dataset, its buffer), /time last


def open_series(
    f: h5py.File, layout: Sequence[SeriesLayout], time_buf: np.ndarray, block_rows: int
) -> tuple[Series, list[tuple[str, np.ndarray]]]:
    """Every dataset of ``layout`` in ``f`` with a buffer of ``block_rows`` rows (``/time``
    with ``time_buf``, last), and the (key, buffer) pairs of the signals."""
    series: Series = []
    buf_items: list[tuple[str, np.ndarray]] = []
    for key, shape, dtype, _ in layout:
        buf: np.ndarray = np.zeros((block_rows, *shape), dtype=dtype)
        series.append((f[key], buf))
        buf_items.append((key, buf))
    series.append((f[schema.TIME], time_buf))
    return series, buf_items


def block_bytes(series: Series, n0: int, k: int, block_rows: int) -> int:
    """[byte] An upper bound of what writing ``k`` rows after row ``n0`` writes: HDF5 writes
    every chunk the rows touch whole, at a new place (a partly filled chunk is rewritten by each
    flush); the raw size of those chunks bounds what lzf/gzip write (within 1 %)."""
    touched = (n0 + k - 1) // block_rows - n0 // block_rows + 1
    return touched * sum(buf.nbytes for _, buf in series)


def write_rows(series: Series, n0: int, k: int) -> None:
    """The first ``k`` buffered rows of every series at row ``n0``, ``/time`` last."""
    for ds, buf in series:
        write_block(ds, n0, buf[:k])


def write_block(ds: h5py.Dataset, start: int, block: np.ndarray) -> None:
    """Set the extent to ``start + len(block)`` rows and write ``block`` there.

    The low-level calls take a third of the time of ``ds.resize`` + ``ds[a:b] = block``.
    """
    ds.id.set_extent((start + block.shape[0], *block.shape[1:]))
    fspace = ds.id.get_space()
    fspace.select_hyperslab((start,) + (0,) * (block.ndim - 1), block.shape)
    ds.id.write(h5py.h5s.create_simple(block.shape), fspace, block)
