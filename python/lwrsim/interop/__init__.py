"""Bridges from lwrsim robots to other rigid-body libraries (optional dependencies)."""
