"""The compiled tick (``tick``: RK4 substeps in contact, ``free_flight`` where no contact can start), the
substep counts, the array layouts the compiled code and its readers share (``layout``, no numba), and the
numba cache check (``jitcache``). Importing the package compiles nothing."""
