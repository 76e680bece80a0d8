"""Running many drops: sweeps and their store, where tasks run (pool, Dask), and the pipelines of the CLI."""
