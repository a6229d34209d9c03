"""Generated suites, the sweep engine that runs them on Dask, its storage, OMPL logs and report."""
