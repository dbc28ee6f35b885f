"""The stride map and what is computed on it: batches, gaits and their eigenvalues, the gait
search, simulations."""
