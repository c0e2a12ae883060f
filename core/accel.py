"""Acceleration structure for arbitrary rays (placeholder)."""

from .intersect import BruteForce


class Grid(BruteForce):
    @classmethod
    def build(cls, centers, radii):
        return cls()
