"""The per-object "Analytic Sphere" override (Auto / Always / Never) that props.py registers."""

from __future__ import annotations

OVERRIDE_ITEMS = (
    ("AUTO", "Auto", "Analytic when the mesh is detected as a sphere"),
    (
        "ALWAYS",
        "Always",
        "Always an analytic sphere (fitted centre, enclosing radius)",
    ),
    ("NEVER", "Never", "Never an analytic sphere"),
)
OVERRIDE_PROPERTY = "analytic_spheres_mode"  # the Object property props.py registers
NEVER_REASON = "override: never"  # the entry of a reference overridden Never (not a skip)


def override_mode(original) -> str:
    """ "AUTO", "ALWAYS" or "NEVER" of an original object ("AUTO" before props.py registers)."""
    return getattr(original, OVERRIDE_PROPERTY, "AUTO")
