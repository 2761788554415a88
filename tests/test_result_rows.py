"""Every analysis result gives its table as ``.rows()``: a margin, a gain limit and a
theorem row one row each, a curve, a grid and a campaign one per result (each still a
list of dicts, as before)."""

import json

import oc_mod
from oc_mod import MRAC, Numerics, scalar_loop
from oc_mod.analysis.rows import Rows
from oc_mod.app.campaign import campaign
from oc_mod.jsonout import dumps

LOOP = scalar_loop()
FAST = Numerics(dt=0.01)


def _json_rows(rows):
    return json.loads(dumps(rows))


def test_a_margin_and_its_curve_give_the_same_row():
    m = oc_mod.delay_margin(LOOP, MRAC(10.0), numerics=FAST, resolution=0.01)
    curve = oc_mod.tdm_curve(LOOP, MRAC(10.0), numerics=FAST, resolution=0.01,
                             executor="serial", progress=False)
    assert isinstance(curve, Rows) and isinstance(curve, list)
    assert curve.rows() == m.rows() == [m.to_dict()]
    assert _json_rows(curve.rows())[0]["tdm_s"] == m.tdm_s
    assert "tdm_s" in curve.columns()


def test_a_gain_limit_and_a_campaign_give_rows():
    g = oc_mod.gain_limit(LOOP, MRAC(), numerics=FAST, gamma_cap=8.0, rel_resolution=0.5)
    assert g.rows() == [g.to_dict()]
    c = campaign(LOOP, MRAC(10.0), gammas=(5.0, 10.0), delays=(0.0, 0.05), tf=2.0)
    assert isinstance(c, Rows) and len(c.rows()) == 4
    assert [r["gamma"] for r in c.rows()] == [5.0, 5.0, 10.0, 10.0]
    rows = c.rows()
    rows[0]["gamma"] = -1.0  # a copy: the result is left alone
    assert c[0]["gamma"] == 5.0
