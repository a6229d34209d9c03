"""Sweeps: a suite file (``suite``) and the scenarios it generates (``generator``), the driver
that runs them on Dask (``engine``), each batch in a process of its own (``isolation``), one
row a run (``runs``) in the sweep folder (``storage``); ``ompl_log`` and ``report`` read the
finished sweep."""
