"""Figure 1 builder: builds and writes, plotted data follow the options, subsets and missing data."""

import numpy as np
import pandas as pd
import pytest
import synthetic as syn
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.figures import figure1, save_figure, trace_xy


def _ax(fig, label):
    found = [a for a in fig.axes if a.get_label() == label]
    assert len(found) == 1, f"axes {label!r}: {[a.get_label() for a in fig.axes]}"
    return found[0]


def _line(ax, gid):
    found = [l for l in ax.lines if l.get_gid() == gid]
    assert len(found) == 1, f"line {gid!r} in {ax.get_label()}: {[l.get_gid() for l in ax.lines]}"
    return found[0]


def _scatter_xy(ax):
    cols = [c for c in ax.collections if c.get_gid() == "frontier_points"]
    assert len(cols) == 1
    return np.asarray(cols[0].get_offsets())


def test_builds_and_writes_pdf_png(panels, tmp_path):
    fig = figure1(panels)
    paths = save_figure(fig, tmp_path / "sub" / "figure1")
    assert [p.name for p in paths] == ["figure1.pdf", "figure1.png"]
    pdf, png = (p.read_bytes() for p in paths)
    assert pdf.startswith(b"%PDF") and len(pdf) > 10_000
    assert png.startswith(b"\x89PNG") and len(png) > 50_000
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["figure1.pdf", "figure1.png"]  # no temp left
    # one column per domain, four axes each, plus the schematic legends (legends are not axes)
    assert [a.get_label() for a in fig.axes if a.get_label().startswith("schematic:")] == [
        "schematic:four_rooms",
        "schematic:taxi",
        "schematic:doorkey",
    ]


@pytest.mark.parametrize("rate", ["raw", "projected"])
def test_frontier_y_follows_rate_option(panels, rate):
    fig = figure1(panels, frontier_rate=rate)
    col = {"raw": "rate_bits", "projected": "projected_bits"}[rate]
    for p in panels:
        f = p["frontier"].sort_values("beta")
        xy = _scatter_xy(_ax(fig, f"frontier:{p['name']}"))
        np.testing.assert_allclose(xy[:, 0], f["distortion"].to_numpy())
        np.testing.assert_allclose(xy[:, 1], 2.0 ** f[col].to_numpy() / p["mdp"].n_pairs)
    # the two options give different y on this data (projected < raw), so the check can fail
    other = {"raw": "projected_bits", "projected": "rate_bits"}[rate]
    f = panels[1]["frontier"].sort_values("beta")
    xy = _scatter_xy(_ax(fig, "frontier:taxi"))
    assert not np.allclose(xy[:, 1], 2.0 ** f[other].to_numpy() / panels[1]["mdp"].n_pairs)


def test_frontier_points_are_labelled_with_beta(panels):
    fig = figure1(panels)
    ax = _ax(fig, "frontier:doorkey")
    texts = [t.get_text() for t in ax.texts]
    assert texts == ["$\\beta$=6", "7", "7.5", "8", "10"]


def test_updates_axis_uses_raw_sweeps_and_clips(panels):
    fig = figure1(panels, compute_axis="updates", max_sweep=30)
    p = panels[2]
    ax = _ax(fig, "returns:doorkey")
    ada = _line(ax, "adaptive")
    x, y = ada.get_xdata(), ada.get_ydata()
    np.testing.assert_array_equal(x, np.arange(31))  # sweep -1 and 0 merged at x = 0, x <= 30
    tr = p["traces"]["adaptive"]
    np.testing.assert_allclose(y[5], tr.loc[tr["sweep"] == 5, "policy_return"].iloc[0])
    base = _line(ax, "base")
    np.testing.assert_array_equal(base.get_xdata(), np.arange(31))
    assert ax.get_xlim() == (0.0, 30.0)
    assert _line(ax, "optimal").get_ydata()[0] == pytest.approx(p["optimal_return"])
    # beta schedule: the adaptive rung betas, held to the right edge
    sched = _line(_ax(fig, "beta:doorkey"), "beta_schedule")
    assert sched.get_drawstyle() == "steps-post"
    assert set(np.round(sched.get_ydata(), 9)) == {6.0, 8.0, 9.0, 10.0}
    assert sched.get_xdata()[-1] == 30


def test_equivalent_sweeps_axis_is_cost_over_n(panels):
    fig = figure1(panels, compute_axis="equivalent_sweeps", max_sweep=30)
    for p in panels:
        n = p["mdp"].n_pairs
        ax = _ax(fig, f"returns:{p['name']}")
        for b, df in p["traces"]["fixed"].items():
            line = _line(ax, f"fixed:{b:.6g}")
            xs = df["cost"].to_numpy() / n
            xs = xs[xs <= 30]
            np.testing.assert_allclose(line.get_xdata(), xs)
        ada = _line(ax, "adaptive")
        tr = p["traces"]["adaptive"]
        # the sweep -1 and 0 rows share cost 0: one point, averaged
        assert np.sum(ada.get_xdata() == 0) == 1
        assert np.all(np.diff(ada.get_xdata()) > 0)
        np.testing.assert_allclose(ada.get_xdata()[:3], (tr["cost"].to_numpy() / n)[[0, 2, 3]])
    assert "equivalent full sweeps" in _ax(fig, "returns:taxi").get_xlabel()


@pytest.mark.parametrize("names", [["taxi"], ["four_rooms", "doorkey"], ["doorkey", "taxi"]])
def test_subsets_of_panels(mdps, names, tmp_path):
    panels = [syn.make_panel(n, mdps[n]) for n in names]
    fig = figure1(panels)
    got = [a.get_label().split(":")[1] for a in fig.axes if a.get_label().startswith("schematic:")]
    assert got == names
    assert fig.get_figwidth() >= 2.6
    paths = save_figure(fig, tmp_path / "f", dpi=50)
    assert all(p.stat().st_size > 0 for p in paths)


def test_missing_data_does_not_crash(mdps, tmp_path):
    never = syn.make_panel("four_rooms", mdps["four_rooms"], reach_optimum=False)
    no_fixed = syn.make_panel("taxi", mdps["taxi"], empty_fixed=True)
    bare = {"name": "doorkey", "mdp": mdps["doorkey"], "frontier": None, "traces": None, "optimal_return": None}
    fig = figure1([never, no_fixed, bare])
    ax = _ax(fig, "returns:four_rooms")
    assert _line(ax, "adaptive").get_ydata().max() < never["optimal_return"]
    assert [l.get_gid() for l in _ax(fig, "returns:taxi").lines] == ["base", "adaptive", "optimal"]
    assert len(_ax(fig, "returns:doorkey").lines) == 0
    assert any("no frontier" in t.get_text() for t in _ax(fig, "frontier:doorkey").texts)
    save_figure(fig, tmp_path / "missing", dpi=50)
    assert (tmp_path / "missing.png").stat().st_size > 0


def test_missing_mdp_and_nan_returns(tmp_path, mdps):
    p = syn.make_panel("taxi", mdps["taxi"])
    p["traces"]["adaptive"].loc[3:6, "policy_return"] = np.nan
    p["traces"]["adaptive"]["beta"] = np.nan
    p["frontier"] = None
    p["traces"]["fixed"] = {}
    p["mdp"] = None
    p["n_pairs"] = 3006
    p["return_ylim"] = (-8, 0)
    # without an MDP (and no frontier), n comes from the panel's n_pairs
    fig = figure1([p], compute_axis="equivalent_sweeps")
    assert _ax(fig, "returns:taxi").get_ylim() == (-8, 0)
    np.testing.assert_allclose(_line(_ax(fig, "returns:taxi"), "base").get_xdata()[:3], [0, 1, 2])
    q = syn.make_panel("taxi", mdps["taxi"])
    q["mdp"] = None  # n from the frontier's n_pairs column
    figure1([q], compute_axis="equivalent_sweeps")
    q["frontier"] = None
    with pytest.raises(ValueError, match="n_pairs"):
        figure1([q], compute_axis="equivalent_sweeps")
    save_figure(fig, tmp_path / "nomdp", formats=("png",), dpi=50)


def test_bad_inputs_name_the_problem(panels):
    with pytest.raises(ValueError, match="compute_axis"):
        figure1(panels, compute_axis="flops")
    with pytest.raises(ValueError, match="frontier_rate"):
        figure1(panels, frontier_rate="exact")
    with pytest.raises(ValueError, match="panels is empty"):
        figure1([])
    with pytest.raises(ValueError, match=r"panels\[0\]\['name'\]"):
        figure1([dict(panels[0], name="sysadmin")])
    bad = dict(panels[0], frontier=panels[0]["frontier"].drop(columns=["rate_bits"]))
    with pytest.raises(ValueError, match="rate_bits"):
        figure1([bad])
    bad = dict(panels[0], traces={"base": panels[0]["traces"]["base"].drop(columns=["cost"])})
    with pytest.raises(ValueError, match=r"\['base'\].*cost"):
        figure1([bad])
    with pytest.raises(ValueError, match="max_sweep"):
        figure1(panels, max_sweep=0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.floats(-5, 5)), min_size=1, max_size=25))
def test_trace_xy_averages_rows_sharing_x(rows):
    df = pd.DataFrame(
        {
            "sweep": [r[0] for r in rows],
            "cost": [3.0 * r[0] for r in rows],
            "policy_return": [r[1] for r in rows],
            "beta": 0.0,
        }
    )
    for axis, n in (("updates", None), ("equivalent_sweeps", 3.0)):
        x, y = trace_xy(df, axis, n)
        assert np.all(np.diff(x) > 0)
        for xi, yi in zip(x, y):
            sel = df["policy_return"][df["sweep"] == xi]
            assert yi == pytest.approx(sel.mean(), abs=1e-12)


@pytest.mark.parametrize("axis", ["updates", "equivalent_sweeps"])
def test_the_plotted_columns_of_a_trace_draw_the_same_figure(panels, axis):
    """A stage hands Figure 1 only :data:`PLOTTED_TRACE_COLUMNS` of each trace (``plotted_trace``):
    every line of every axes is the same as with the whole traces (with a column it does not read)."""
    import copy

    from rdabs.figures.figure1 import PLOTTED_TRACE_COLUMNS, plotted_trace

    full = copy.deepcopy(panels)
    for p in full:
        for kind, tr in p["traces"].items():
            for df in tr.values() if kind == "fixed" else [tr]:
                df["bound"] = np.linspace(0.0, 1.0, len(df))  # a column the figure never reads
    reduced = copy.deepcopy(full)
    for p in reduced:
        tr = p["traces"]
        for kind in list(tr):
            if kind == "fixed":
                tr[kind] = {b: plotted_trace(df) for b, df in tr[kind].items()}
            else:
                tr[kind] = plotted_trace(tr[kind])
            for df in tr[kind].values() if kind == "fixed" else [tr[kind]]:
                assert tuple(df.columns) == PLOTTED_TRACE_COLUMNS

    def lines(fig):
        return [
            (a.get_label(), ln.get_gid(), np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
            for a in fig.axes
            for ln in a.lines
        ]

    a, b = lines(figure1(full, compute_axis=axis)), lines(figure1(reduced, compute_axis=axis))
    assert len(a) == len(b) > 6
    for (la, ga, xa, ya), (lb, gb, xb, yb) in zip(a, b):
        assert (la, ga) == (lb, gb)
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(ya, yb)
