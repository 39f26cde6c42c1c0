"""Resolved spheres: the DEM (contact laws, contacts, integration) and their coupling."""
