"""Studies built on runs: parameter sweeps (on a Dask cluster or locally), ballistic limits and
V50, and the paper's scenes used by ``scenarios/`` and the ``taichi-dem`` command line.
"""
