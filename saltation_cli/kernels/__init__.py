"""numba kernels: arrays and scalars in, arrays written in place (see README.md)."""

from saltation_cli.kernels.compile_speed import install as _install_compile_speed

_install_compile_speed()  # before any kernel compiles: same kernels, less typing time
