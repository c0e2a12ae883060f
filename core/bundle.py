"""Coherent ray bundles (placeholder until the binned paths land)."""


def shared_origin(rays):
    return None


def shared_direction(rays):
    return None
