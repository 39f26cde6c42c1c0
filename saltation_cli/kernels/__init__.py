"""Numba kernels (arrays in, arrays written in place), each with a plain numpy reference twin."""
