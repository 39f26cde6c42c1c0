"""Benchmarks behind ``saltate bench``: measured cost per cell, marker or particle."""
