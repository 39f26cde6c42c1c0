"""Statistics: accumulators sampled during statistics phases, and their analysis."""
