"""The compiled core: DOP853 stance, closed-form flight, the stride and batch kernels, the
compiled Newton, the Appendix's analytic map, status codes and the kernel cache."""
