"""Things that run the runner many times: ``compare`` (several runs side by side; ``--ensemble``),
``sweep`` (a grid of runs) and ``maxpush`` (the largest push a scenario survives, by bisection), on
one batch engine (``engine``: local processes by default, Dask with a scheduler) and with one
result table (``table``: rich, CSV and JSON). The papers' own studies live in
:mod:`balancectl.studies`."""
