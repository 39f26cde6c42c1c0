"""The sphere bed: import and export of sphere files, the generator, water-working."""
