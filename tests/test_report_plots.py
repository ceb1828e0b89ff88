"""The report's plots: points where the values put them, misses marked, bad sizes refused."""

import numpy as np
import pytest

from geolevel.errors import InputError
from geolevel.report_plots import error_plots, scatter_plot


def _blue(img):
    return np.argwhere((img[:, :, 2] > 150) & (img[:, :, 0] < 80))


def test_a_point_lands_where_its_value_puts_it():
    img = scatter_plot([5.0], [1.0], x_label="x", y_label="y", title="t", x_range=(0, 10), y_range=(0.01, 100.0))
    ys, xs = _blue(img).T
    # plot area x 70..620, y 50..370: x=5 is the middle, y=1 the middle decade of four
    assert abs(xs.mean() - 345) < 2 and abs(ys.mean() - 210) < 2


def test_misses_are_drawn_in_red_above_the_plot():
    img = scatter_plot([], [], [5.0], x_label="x", y_label="y", title="t", x_range=(0, 10))
    red = np.argwhere((img[:, :, 0] > 180) & (img[:, :, 1] < 90))
    assert len(red) and red[:, 0].max() < 50


def test_error_plots_of_records_without_elevation():
    recs = [{"status": "ok", "liquid_h_mm": 10.5, "gt": {"liquid_h_mm": 10.0, "elevation_deg": None, "fill_fraction": 0.3}}]
    plots = error_plots(recs)
    assert len(_blue(plots["error_vs_fill"])) > 0 and len(_blue(plots["error_vs_elevation"])) == 0


def test_bad_size():
    with pytest.raises(InputError, match=r"size\[0\]"):
        scatter_plot([1], [1], x_label="x", y_label="y", title="t", size=(10, 400))
