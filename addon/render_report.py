"""The one line a render reports about what it left out or approximated: objects that are not
spheres and were not traced, spheres that cannot be rendered, other meshes left out without
embreex, and the effects and material features the scene asks for that the render does not do
(the extraction's ``warning()`` and ``notes``)."""

from __future__ import annotations

from .core.emitters import left_out_note


def left_out_line(extraction, found=None, *extra: str) -> str:
    """What the render left out or approximated, the parts joined by '; ' ('' for nothing):
    objects skipped as no sphere (where they were not traced as meshes), the extraction's
    warning (no spheres, spheres that cannot be rendered), other meshes left out, the
    extraction's notes (effects, material features), emission that lights nothing.
    extraction: the add-on's Extraction; found: the render's hybrid.SceneBackend (None: none
    built); extra: further parts (e.g. objects hidden only in the viewport)."""
    parts = []
    traced = found is not None and found.traced
    if extraction.skipped and extraction.primitive_count and not traced:
        parts.append(extraction.skipped_summary())
    parts.append(extraction.warning())
    if found is not None:
        parts.append(found.left_out)
    parts.extend(extraction.notes)
    parts.append(left_out_note(extraction.scene))
    parts.extend(extra)
    return "; ".join(dict.fromkeys(part for part in parts if part))


class OncePerChange:
    """Says a line only when it differs from the last one said for the same key (an animation
    reports once, not once per frame), or when ``fresh`` (a new render job)."""

    def __init__(self):
        self._last: dict = {}

    def __call__(self, key, line: str, fresh: bool = False) -> bool:
        """Whether to say ``line`` now (never for ''); remembers it."""
        said = bool(line) and (fresh or self._last.get(key) != line)
        self._last[key] = line
        return said
