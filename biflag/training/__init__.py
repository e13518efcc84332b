"""Training: the run's files, the protocol's draws, neat-python's run with our evaluation, and the sweep on Dask."""
