"""Run directories, manifests, checkpoints and field output."""
