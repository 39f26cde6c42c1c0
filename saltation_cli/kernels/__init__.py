"""numba kernels: arrays and scalars in, arrays written in place (see README.md)."""
