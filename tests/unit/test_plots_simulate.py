"""The simulation plots draw what the run produced, on the axes and in the units they claim."""

from __future__ import annotations

import numpy as np
import pytest

from quadtune.config import build_scenario
from quadtune.core import frames, transient
from quadtune.plots import simulate as plots
from quadtune.sim.simulate import simulate


@pytest.fixture(scope="module")
def result():
    return simulate(build_scenario({"simulation": {"duration_s": 3.0}}))


@pytest.fixture(scope="module")
def closed_forms(result):
    g = result.scenario.gains
    actual = plots.transient_series(result)
    p0, v0 = result.log["pos_ned_m"][0], result.log["vel_ned_m_s"][0]
    _, fx, fy = result.curve.eval(p0[:1], p0[1:2])[:3]
    t = np.linspace(0.0, result.scenario.simulation.duration_s, 301)
    f_dot0 = float(fx[0] * v0[0] + fy[0] * v0[1])
    return {
        "t_s": t,
        "F": transient.second_order(t, actual["F"][0], f_dot0, g.k_f, g.alpha_f),
        "Z": transient.second_order(t, actual["Z"][0], -v0[2], g.k_z, g.alpha_z),
        "V": transient.first_order(t, actual["V"][0], g.alpha_v),
    }


def _line(ax, gid):
    lines = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(lines) == 1, f"expected one line {gid!r}, found {len(lines)}"
    return lines[0]


def test_xy_reference_is_the_curve_in_a_map_view(result):
    fig = plots.xy_figure(result)
    (ax,) = fig.axes
    pts = result.curve.points_m
    ref = _line(ax, "reference")
    # east to the right, north up
    np.testing.assert_array_equal(ref.get_xdata(), pts[:, 1])
    np.testing.assert_array_equal(ref.get_ydata(), pts[:, 0])
    flown = _line(ax, "flown")
    np.testing.assert_array_equal(flown.get_xdata(), result.log["pos_ned_m"][:, 1])
    np.testing.assert_array_equal(flown.get_ydata(), result.log["pos_ned_m"][:, 0])
    assert ax.get_xlabel() == "y east [m]"
    assert ax.get_ylabel() == "x north [m]"
    assert ax.get_aspect() == 1.0


def test_xy_view_keeps_counter_clockwise_counter_clockwise(result):
    """Seen from above, a ccw path must turn ccw in the picture (positive signed area)."""
    assert result.scenario.movement.direction == "ccw"
    (ax,) = plots.xy_figure(result).axes
    ref = _line(ax, "reference")
    cu, cv = np.mean(ref.get_xdata()), np.mean(ref.get_ydata())
    # the traced polyline's order is not the direction of travel; the flown path's is
    flown = _line(ax, "flown")
    u, v = np.asarray(flown.get_xdata()), np.asarray(flown.get_ydata())
    turn = np.unwrap(np.arctan2(v - cv, u - cu))
    assert turn[-1] - turn[0] > 0.5  # radians turned anticlockwise on the page


def test_3d_reference_sits_at_z_ref_with_floor_projections(result):
    fig = plots.path_3d_figure(result)
    (ax,) = fig.axes
    pts = result.curve.points_m
    xs, ys, zs = _line(ax, "reference").get_data_3d()
    np.testing.assert_array_equal(xs, pts[:, 1])
    np.testing.assert_array_equal(ys, pts[:, 0])
    np.testing.assert_allclose(zs, result.scenario.movement.z_ref_m)
    fx, fy, fz = _line(ax, "flown").get_data_3d()
    np.testing.assert_allclose(fz, -result.log["pos_ned_m"][:, 2])  # height positive up
    _, _, floor = _line(ax, "floor_flown").get_data_3d()
    assert np.all(floor == 0.0)
    assert ax.get_zlabel() == "height [m]"
    assert "east [m]" in ax.get_xlabel() and "north [m]" in ax.get_ylabel()


def test_attitude_axes_are_degrees_of_the_log(result):
    fig = plots.attitude_figure(result)
    assert len(fig.axes) == 3
    euler = frames.euler_from_quat(result.log["q_ned_frd"])
    for i, ax in enumerate(fig.axes):
        assert ax.get_ylabel().endswith("[deg]")
        angle = np.unwrap(euler[:, i]) if i == 2 else euler[:, i]
        np.testing.assert_allclose(_line(ax, "actual").get_ydata(), np.degrees(angle))
    roll_ref = _line(fig.axes[0], "reference").get_ydata()
    np.testing.assert_allclose(roll_ref, np.degrees(result.log["euler_ref_rad"][:, 0]), atol=1e-9)
    # the run tilts: a plot of zeros or of radians would not reach a degree
    assert np.max(np.abs(roll_ref)) > 1.0
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_transient_series_are_f_z_v():
    res = simulate(build_scenario({"simulation": {"duration_s": 1.0}}))
    s = plots.transient_series(res)
    pos = res.log["pos_ned_m"]
    c, r = res.scenario.trajectory.center_m, res.scenario.trajectory.radius_m
    np.testing.assert_allclose(s["F"], np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1]) - r,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(s["Z"], -pos[:, 2] - res.scenario.movement.z_ref_m, atol=1e-12)
    assert s["V"][0] == pytest.approx(-res.scenario.movement.v_ref_m_s)  # starts from rest


def test_transient_figure_plots_both_and_their_gap(result, closed_forms):
    actual = plots.transient_series(result)
    fig = plots.transient_figure(actual["t_s"], actual, closed_forms)
    left, right = fig.axes[0::2], fig.axes[1::2]
    for ax, key, unit in zip(left, "FZV", ("[m]", "[m]", "[m/s]"), strict=True):
        assert ax.get_ylabel().startswith(key) and ax.get_ylabel().endswith(unit)
        np.testing.assert_array_equal(_line(ax, "actual").get_ydata(), actual[key])
        np.testing.assert_array_equal(_line(ax, "guaranteed").get_xdata(), closed_forms["t_s"])
        np.testing.assert_array_equal(_line(ax, "guaranteed").get_ydata(), closed_forms[key])
    gap = _line(right[0], "gap").get_ydata()
    np.testing.assert_allclose(gap[0], 0.0, atol=1e-12)  # same initial deviation
    expected = actual["F"] - np.interp(actual["t_s"], closed_forms["t_s"], closed_forms["F"])
    np.testing.assert_allclose(gap, expected)
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_transient_figure_rejects_mismatched_series(result, closed_forms):
    actual = plots.transient_series(result)
    short = dict(actual, Z=actual["Z"][:-1])
    with pytest.raises(ValueError, match="actual\\['Z'\\]"):
        plots.transient_figure(actual["t_s"], short, closed_forms)


def test_f_unit_follows_the_shape():
    sq = build_scenario({"trajectory": {"form": "squared"}}).trajectory
    assert plots.unit_of_f(sq) == "m²"
    assert plots.unit_of_f(build_scenario({}).trajectory) == "m"


def test_save_all_writes_four_pngs(result, closed_forms, tmp_path):
    paths = plots.save_all(result, closed_forms, tmp_path / "out")
    assert [p.name for p in paths] == list(plots.FILENAMES.values())
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > 10_000


def test_save_all_takes_the_flown_series_with_the_closed_forms(
    result, closed_forms, tmp_path, monkeypatch
):
    """The nested form {"guaranteed", "actual"} plots the given flown series, not its own."""
    actual = plots.transient_series(result)
    marked = dict(actual, F=actual["F"] + 1.0)
    seen = {}
    real = plots.transient_figure

    def spy(t_s, act, guar, **kw):
        seen["F"], seen["guar"] = np.asarray(act["F"]), guar
        return real(t_s, act, guar, **kw)

    monkeypatch.setattr(plots, "transient_figure", spy)
    plots.save_all(result, {"guaranteed": closed_forms, "actual": marked}, tmp_path)
    np.testing.assert_array_equal(seen["F"], marked["F"])
    assert seen["guar"] is closed_forms
