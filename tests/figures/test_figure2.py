"""Figure 2 builder: builds and writes, panel B/C plotted data, missing data, input checks."""

import numpy as np
import pytest
import synthetic as syn

from rdabs.figures import figure2, save_figure


def _ax(fig, label):
    (ax,) = [a for a in fig.axes if a.get_label() == label]
    return ax


def _line(ax, gid):
    (line,) = [l for l in ax.lines if l.get_gid() == gid]
    return line


@pytest.fixture()
def data():
    return syn.make_sysadmin()


def test_builds_and_writes(data, tmp_path):
    fig = figure2(*data)
    paths = save_figure(fig, tmp_path / "figure2")
    pdf, png = (p.read_bytes() for p in paths)
    assert pdf.startswith(b"%PDF") and len(pdf) > 5_000
    assert png.startswith(b"\x89PNG") and len(png) > 20_000


def test_panel_b_points_and_stars(data):
    frontier, selected, _ = data
    # shuffle rows: the plot must order each N's points by effective size itself
    frontier = frontier.sample(frac=1.0, random_state=3)
    fig = figure2(frontier, selected, None)
    ax = _ax(fig, "frontiers")
    for N in range(2, 8):
        f = frontier[frontier["N"] == N]
        line = _line(ax, f"frontier:N={N}")
        y_exp = 2.0 ** f["projected_bits"].to_numpy() / f["n_pairs"].to_numpy()
        x_exp = f["distortion"].to_numpy() / f["max_d"].to_numpy()
        order = np.argsort(y_exp, kind="stable")
        np.testing.assert_allclose(line.get_ydata(), y_exp[order])
        np.testing.assert_allclose(line.get_xdata(), x_exp[order])
        assert np.all(np.diff(line.get_ydata()) >= 0)
        star = _line(ax, f"star:N={N}")
        s = selected[selected["N"] == N].iloc[0]
        assert star.get_marker() == "*"
        assert (star.get_xdata()[0], star.get_ydata()[0]) == pytest.approx((s["x"], s["y"]))


def test_panel_c_series(data):
    fig = figure2(*data)
    ax = _ax(fig, "scaling")
    sc = data[2].sort_values("N")
    styles = {
        "total_rate": ("black", "D", "-"),
        "state_rate": ("#1f77b4", "o", "--"),
        "action_rate": ("#2ca02c", "s", "--"),
        "normalised_distortion": ("#d62728", "^", "-"),
    }
    for col, (colour, marker, ls) in styles.items():
        line = _line(ax, col)
        np.testing.assert_array_equal(line.get_xdata(), sc["N"].to_numpy())
        np.testing.assert_allclose(line.get_ydata(), sc[col].to_numpy())
        assert line.get_color() == colour and line.get_marker() == marker and line.get_linestyle() == ls


def test_ring_marks_the_down_machines(data):
    fig = figure2(*data, ring_n=6, down=(2, 5))
    ax = _ax(fig, "ring")
    labels = [t.get_text() for t in ax.texts if t.get_text().startswith("M")]
    assert labels == [f"M{i}" for i in range(1, 7)]
    boxes = [p for p in ax.patches if p.__class__.__name__ == "FancyBboxPatch"]
    down = [i for i, b in enumerate(boxes) if b.get_facecolor()[0] > 0.8 and b.get_facecolor()[1] < 0.6]
    assert down == [2, 5]  # M3 and M6


def test_missing_inputs(data, tmp_path):
    frontier, selected, scaling = data
    for args in [
        (None, None, None),
        (frontier, None, None),
        (frontier.iloc[:0], selected, scaling),
        (frontier[frontier["N"] <= 3], selected[selected["N"] <= 3], scaling.iloc[:1]),
    ]:
        fig = figure2(*args)
        save_figure(fig, tmp_path / "f2", formats=("png",), dpi=50)
        assert (tmp_path / "f2.png").stat().st_size > 0


def test_bad_inputs(data):
    frontier, selected, scaling = data
    with pytest.raises(ValueError, match="max_d"):
        figure2(frontier.drop(columns=["max_d"]), selected, scaling)
    with pytest.raises(ValueError, match="selected.*'y'"):
        figure2(frontier, selected.drop(columns=["y"]), scaling)
    with pytest.raises(ValueError, match="down machines"):
        figure2(frontier, selected, scaling, ring_n=6, down=(6,))
    with pytest.raises(ValueError, match="ring_n"):
        figure2(frontier, selected, scaling, ring_n=1, down=())
