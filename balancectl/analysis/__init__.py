"""Analysis of runs and of controllers: metrics, plots, compare tables, linearised stability."""
