"""Gaits as parameters change: branches by continuation, switching at flips and +1s,
boundaries in two parameters, perturbations and basins."""
