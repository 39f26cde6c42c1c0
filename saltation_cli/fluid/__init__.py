"""Fluid solver on the uniform staggered (MAC) grid."""
