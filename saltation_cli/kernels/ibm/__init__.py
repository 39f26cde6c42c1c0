"""The immersed boundary kernels: marker stencils, slab colouring, the fused
interpolation and spreading, and the per-component reference maps."""
