"""Benchmark execution: resumable result files, isolated tasks, Dask fan-out."""
