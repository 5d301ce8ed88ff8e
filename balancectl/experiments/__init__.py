"""Things that run the runner: ``compare`` (several runs side by side), ``sweep`` (a grid of runs on
Dask), ``maxpush`` (the largest push a scenario survives, by bisection on Dask), ``drift`` (classical's
strobed drift over a family of gains: Nava et al. 2016, Fig. 2)."""
