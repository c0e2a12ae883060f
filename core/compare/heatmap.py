"""Error heatmaps as RGBA float images with a colour-scale legend drawn in (pure numpy).

Images are (H + legend, W, 4) float32 in [0, 1], rows top-first (numpy / PNG order; Blender
image pixels start at the bottom row: hand them over through ``core.frame.to_blender``).
The legend strip under the image holds the colour bar and its scale (min, middle, max) in a
small built-in bitmap font. The product saves them through Blender's image output.
"""

from __future__ import annotations

import numpy as np

# matplotlib's viridis at 17 evenly spaced points (linear interpolation in between).
VIRIDIS = np.array(
    [
        [0.2670, 0.0049, 0.3294],
        [0.2823, 0.0950, 0.4173],
        [0.2788, 0.1755, 0.4834],
        [0.2590, 0.2515, 0.5247],
        [0.2297, 0.3224, 0.5457],
        [0.1994, 0.3876, 0.5546],
        [0.1727, 0.4488, 0.5579],
        [0.1490, 0.5081, 0.5573],
        [0.1276, 0.5669, 0.5506],
        [0.1206, 0.6258, 0.5335],
        [0.1579, 0.6838, 0.5017],
        [0.2461, 0.7389, 0.4520],
        [0.3692, 0.7889, 0.3829],
        [0.5160, 0.8312, 0.2943],
        [0.6785, 0.8637, 0.1895],
        [0.8456, 0.8873, 0.0997],
        [0.9932, 0.9062, 0.1439],
    ]
)
NO_DATA = (0.12, 0.12, 0.12, 1.0)  # pixels where the error is undefined (background)
LEGEND_BG = (0.0, 0.0, 0.0, 1.0)
TEXT = (1.0, 1.0, 1.0, 1.0)
SILHOUETTE_COLORS = {
    "both": (0.55, 0.55, 0.55, 1.0),
    "analytic only": (0.90, 0.20, 0.15, 1.0),
    "mesh only": (0.15, 0.45, 0.95, 1.0),
}

# 3x5 glyphs, rows top to bottom ('#' = ink).
_GLYPHS = {
    "0": ("###", "#.#", "#.#", "#.#", "###"),
    "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"),
    "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"),
    "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"),
    "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"),
    "9": ("###", "#.#", "###", "..#", "###"),
    ".": ("...", "...", "...", "...", ".#."),
    "-": ("...", "...", "###", "...", "..."),
    "+": ("...", ".#.", "###", ".#.", "..."),
    "e": ("...", "###", "##.", "#..", "###"),
    " ": ("...", "...", "...", "...", "..."),
    "A": (".#.", "#.#", "###", "#.#", "#.#"),
    "B": ("##.", "#.#", "##.", "#.#", "##."),
    "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"),
    "G": ("###", "#..", "#.#", "#.#", "###"),
    "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"),
    "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": ("###", "#.#", "#.#", "#.#", "###"),
    "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": ("###", "#..", "###", "..#", "###"),
    "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."),
    "%": ("#.#", "..#", ".#.", "#..", "#.#"),
}


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """(5*scale, 4*len*scale) bool bitmap of ``text`` (unknown characters draw as blanks)."""
    cols = []
    for ch in text:
        glyph = _GLYPHS.get(ch, _GLYPHS.get(ch.upper(), _GLYPHS[" "]))
        g = np.array([[c == "#" for c in row] for row in glyph], dtype=bool)
        cols.append(np.pad(g, ((0, 0), (0, 1))))
    mask = np.concatenate(cols, axis=1) if cols else np.zeros((5, 0), dtype=bool)
    return np.kron(mask, np.ones((scale, scale), dtype=bool))


def _draw_text(img, text, top, left, scale, color=TEXT):
    """Stamp text into img (H, W, 4) in place, clipped to the image."""
    mask = text_mask(text, scale)
    h, w = img.shape[:2]
    left = int(np.clip(left, 0, max(w - mask.shape[1], 0)))
    mh, mw = min(mask.shape[0], h - top), min(mask.shape[1], w - left)
    if mh <= 0 or mw <= 0:
        return
    region = img[top : top + mh, left : left + mw]
    region[mask[:mh, :mw]] = color


def colormap(x) -> np.ndarray:
    """Viridis RGB (..., 3) of values x in [0, 1] (clipped)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0) * (len(VIRIDIS) - 1)
    i = np.minimum(np.floor(x).astype(np.int64), len(VIRIDIS) - 2)
    f = (x - i)[..., None]
    return VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f


def _scale(width: int) -> int:
    return int(max(1, min(4, width // 160)))


def _legend_strip(width: int, scale: int) -> np.ndarray:
    return np.broadcast_to(np.array(LEGEND_BG, np.float32), (17 * scale, width, 4)).copy()


def error_heatmap(values, vmin: float = 0.0, vmax: float | None = None) -> np.ndarray:
    """Heatmap of an (H, W) error image (NaN = undefined) with a colour bar and its scale.

    vmin, vmax: the colour range (vmax default: the largest finite value). Returns
    (H + 17*s, W, 4) float32, s = max(1, W // 160) (capped at 4) the legend's pixel scale.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2:
        raise ValueError(f"values must be an (H, W) image; got shape {v.shape}")
    finite = np.isfinite(v)
    if vmax is None:
        vmax = float(v[finite].max()) if finite.any() else 1.0
    if not (np.isfinite(vmin) and np.isfinite(vmax)):
        raise ValueError(f"vmin and vmax must be finite; got {vmin}, {vmax}")
    if vmax < vmin:
        raise ValueError(f"vmax must be >= vmin; got {vmin}, {vmax}")
    if vmax == vmin:  # a constant image: any non-empty range shows it
        vmax = vmin + max(abs(vmin), 1.0) * 1e-9
    h, w = v.shape
    img = np.empty((h, w, 4), dtype=np.float32)
    img[:] = NO_DATA
    img[finite, :3] = colormap((v[finite] - vmin) / (vmax - vmin))
    s = _scale(w)
    strip = _legend_strip(w, s)
    margin = min(4 * s, w // 8)
    bar = np.linspace(0.0, 1.0, max(w - 2 * margin, 1))
    strip[2 * s : 8 * s, margin : margin + len(bar), :3] = colormap(bar)[None]
    labels = [(vmin, margin), ((vmin + vmax) / 2, w // 2), (vmax, w - margin)]
    for value, x in labels:
        text = f"{value:.3g}"
        width_px = 4 * s * len(text)
        left = x if x == margin else (x - width_px // 2 if x == w // 2 else x - width_px)
        _draw_text(strip, text, 10 * s, left, s)
    return np.concatenate([img, strip], axis=0)


def silhouette_heatmap(analytic_hit, mesh_hit) -> np.ndarray:
    """Silhouette difference of two (H, W) bool coverage images, with a key.

    Colours: both = grey, analytic only = red, mesh only = blue, neither = dark. Returns
    (H + 17*s, W, 4) float32; the key under the image names them: BOTH, A ONLY, M ONLY.
    """
    a = np.asarray(analytic_hit, dtype=bool)
    m = np.asarray(mesh_hit, dtype=bool)
    if a.ndim != 2 or a.shape != m.shape:
        raise ValueError(f"coverage images must be (H, W) of one shape; got {a.shape}, {m.shape}")
    h, w = a.shape
    img = np.empty((h, w, 4), dtype=np.float32)
    img[:] = NO_DATA
    img[a & m] = SILHOUETTE_COLORS["both"]
    img[a & ~m] = SILHOUETTE_COLORS["analytic only"]
    img[m & ~a] = SILHOUETTE_COLORS["mesh only"]
    s = _scale(w)
    strip = _legend_strip(w, s)
    keys = [("BOTH", "both"), ("A ONLY", "analytic only"), ("M ONLY", "mesh only")]
    cell = w // 3
    for k, (label, name) in enumerate(keys):
        left = k * cell + s
        strip[2 * s : 8 * s, left : left + 6 * s] = SILHOUETTE_COLORS[name]
        _draw_text(strip, label, 10 * s, left, s)
    return np.concatenate([img, strip], axis=0)


def comparison_heatmaps(pixels) -> dict[str, np.ndarray]:
    """The three heatmaps of a core.compare.report.PixelErrors: depth error (relative to the
    radius), normal error (degrees) and silhouette difference, as RGBA float32 images."""
    return {
        "depth_error": error_heatmap(np.abs(pixels.depth_rel)),
        "normal_error": error_heatmap(pixels.normal_deg),
        "silhouette": silhouette_heatmap(pixels.analytic_hit, pixels.mesh_hit),
    }
