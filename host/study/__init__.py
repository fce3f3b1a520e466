"""The replication study: grids of plans as Dask tasks, results as JSON lines, a report."""
