"""core.backends.hits.Hits: the full (N, 3) form and the at-the-hits form are the same record."""

import numpy as np
import pytest

from core.backends.hits import Hits


def test_rows_and_full_arrays_are_one_record():
    rng = np.random.default_rng(0)
    prim = np.array([-1, 4, -1, 0, 2])
    h = np.flatnonzero(prim >= 0)
    pos, nrm = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    t = np.where(prim >= 0, 1.0, np.inf)
    compact = Hits(t, prim, prim.copy(), rows=(h, pos, nrm))
    assert compact.position.shape == (5, 3) and (compact.position[[0, 2]] == 0).all()
    assert np.array_equal(compact.position[h], pos) and np.array_equal(compact.normal[h], nrm)
    full = Hits(t, prim, prim.copy(), compact.position.copy(), compact.normal.copy())
    index, p, n = full.at_hits()
    assert np.array_equal(index, h) and np.array_equal(p, pos) and np.array_equal(n, nrm)
    full.position = np.ones((5, 3))  # replacing an array drops the stale rows
    assert np.array_equal(full.at_hits()[1], np.ones((3, 3)))
    assert np.array_equal(full.at_hits()[2], nrm)
    with pytest.raises(ValueError, match="rows"):
        Hits(t, prim, prim)
