"""Atlases: stability over a grid of design parameters, computed by rows (``grid``), on one core
or a Dask cluster (``run``), into a Zarr store that resumes and heals (``store``). (The folder is
``atlases``: ``hopperlab.atlas`` is the function.)"""
