"""Sweeps: many runs of the Section V system (Monte-Carlo, gains, rates) on a Dask cluster.

``spec`` reads a sweep file, ``engine`` runs it (``cluster`` connects, ``worker`` is what each task
runs), ``table`` keeps the rows, ``plots`` sums them up.
"""
