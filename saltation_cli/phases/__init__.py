"""The phases of a run and the engine that runs them in order."""
