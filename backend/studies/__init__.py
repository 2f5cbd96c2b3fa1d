"""Gain studies: gains x scenarios (spec), their points (plan), the estimate of their cost, their
execution on Dask (cluster, execute), the Pareto fronts, storage, the runner and the service."""
