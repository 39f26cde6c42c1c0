"""The soft-sphere DEM kernels: the contact parameters record, the contact loads of the
pair loop, velocity-Verlet sub-stepping, and their plain numpy twins."""
