"""The compiled engines (Numba): the single-robot kernel, the fleet kernel and the
decision step they share. Internal: the front doors are :func:`etnav.simulate` and
:func:`etnav.simulate_fleet`."""
