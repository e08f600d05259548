"""Tooling around the pipeline: the command line, sweeps and the benchmark."""
