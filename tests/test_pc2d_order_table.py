"""pc2d's series-order table (built at import, lowest order first on the undecided cells only)
against the plain construction: every order's tail bound on every cell, the lowest order that
meets the tolerance kept. The two must agree cell for cell."""

import math

import numpy as np

from rmm.risk import pc2d


def test_order_table_is_the_lowest_order_meeting_the_bound_in_every_cell():
    gu = 10.0 ** np.arange(pc2d._TAB_LO, pc2d._TAB_HI_U + pc2d._TAB_STEP, pc2d._TAB_STEP)
    gr = 10.0 ** np.arange(pc2d._TAB_LO, pc2d._TAB_HI_R + pc2d._TAB_STEP, pc2d._TAB_STEP)
    uu, rr = np.meshgrid(gu, gr, indexing="ij")
    ref = np.full((gu.size + 1, gr.size + 1), pc2d._C_QUAD, dtype=np.int8)
    for i in range(len(pc2d._SERIES_ORDERS) - 1, -1, -1):  # highest first, lower ones overwrite
        ok = pc2d._log_tail_bound(pc2d._SERIES_ORDERS[i], uu, rr) <= math.log(pc2d._SERIES_TOL)
        ref[:-1, :-1][ok] = i
    assert np.array_equal(pc2d._ORDER_TABLE, ref)
    assert set(np.unique(ref)) == set(range(len(pc2d._SERIES_ORDERS) + 1))  # every class used
