import numpy as np
import pytest

from brdfx.errors import BrdfxError
from brdfx.model.plans import glossy_mask
from brdfx.measurement.plan_file import get_plan


def test_ds1_matches_table_1():
    p = get_plan("DS1")
    assert np.array_equal(np.unique(p.theta_i), np.arange(-60, 61, 5))
    assert len(p) == 909
    sel = p.theta_i == 0
    tr = p.theta_r[sel]
    assert set(np.arange(-60, 61, 5)) <= set(tr)          # diffuse: every 5 degrees
    assert set(np.arange(-7, 8, 1)) <= set(tr)            # glossy: every degree within 7 of the mirror
    assert len(tr) == 37
    assert np.all(np.abs(p.theta_r) <= 60)


def test_ds2_ds3_match_table_3_and_lie_on_ds1():
    ds1 = {tuple(x) for x in get_plan("DS1").pairs()}
    for name, si, sd, sg in (("DS2", 15, 10, 2), ("DS3", 30, 20, 3)):
        p = get_plan(name)
        assert np.array_equal(np.unique(p.theta_i), np.arange(-60, 61, si))
        tr = p.theta_r[p.theta_i == 0]
        assert set(np.arange(-60, 61, sd)) <= set(tr)
        glossy = tr[glossy_mask(0 * tr, tr)]
        assert set(np.diff(np.sort(glossy[np.abs(glossy) <= 7]))) <= {float(sg), float(sd) - 6, 1.0, 2.0, 4.0, 6.0}
        assert {tuple(x) for x in p.pairs()} <= ds1


def test_ds4_is_table_4():
    p = get_plan("ds4")
    assert p.pairs().tolist() == [[30, -60], [30, -20], [30, 20], [30, 28], [30, 36], [30, 60]]


def test_plan_file_and_errors(tmp_path):
    f = tmp_path / "mine.csv"
    f.write_text("theta_i,theta_r\n10,20\n10,-5\n")
    assert get_plan(str(f)).pairs().tolist() == [[10, 20], [10, -5]]
    f.write_text("theta_i,theta_r\n10,x\n")
    with pytest.raises(BrdfxError, match="line 2"):
        get_plan(str(f))
    f.write_text("theta_i,theta_r\n10,20\n10,20\n")
    with pytest.raises(BrdfxError, match="repeats"):
        get_plan(str(f))
    with pytest.raises(BrdfxError, match="unknown plan"):
        get_plan("DS9")
