"""Nearest-hit bookkeeping: (t, index) pairs reduced with the tie rule "smaller index wins"."""

from __future__ import annotations

import numpy as np

NO_HIT = -1
_BIG = np.iinfo(np.int64).max


def merge_nearest(best_t, best_i, rays, t, index) -> None:
    """Fold candidate hits into (best_t, best_i) in place.

    best_t (N,), best_i (N,) int64: the running nearest hit per ray. rays (K,) int: distinct ray
    indices; t (K,), index (K,) int64: one candidate each. A candidate wins when it is nearer, or
    equally near with a smaller sphere index.
    """
    old_t = best_t[rays]
    old_i = best_i[rays]
    better = (t < old_t) | ((t == old_t) & (index < old_i) & np.isfinite(t))
    if better.any():
        best_t[rays[better]] = t[better]
        best_i[rays[better]] = index[better]


def segment_nearest(t, index, starts):
    """Nearest (t, index) of each contiguous segment of a pair list.

    t (P,), index (P,) int64: candidate hits grouped by ray; starts (S,) int: first pair of each
    non-empty segment, ascending. Returns (t (S,), index (S,) int64), index -1 where t is inf.
    """
    t_seg = np.minimum.reduceat(t, starts)
    seg_of_pair = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(t))))
    cand = np.where(t == t_seg[seg_of_pair], index, _BIG)
    i_seg = np.minimum.reduceat(cand, starts)
    i_seg = np.where(np.isfinite(t_seg), i_seg, NO_HIT)
    return t_seg, i_seg
