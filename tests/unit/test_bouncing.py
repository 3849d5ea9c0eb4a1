"""Contact loss, the predicted print and stripe statistics (flexmbs.app.bouncing) on synthetic cases.

Synthetic records are sampled at 1e-4 s; at 12.5 m/s one 12.5 mm image row passes
in 1 ms (10 samples), so stripe positions are exact in rows and partial rows have
known fractions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.app.bouncing import BouncingError, contact_loss, predicted_print, stripe_statistics
from flexmbs.models.contact import nip_spring_positions_m
from flexmbs.models.print_image import coverage_function, default_plate_image, load_plate_image

DT_S = 1e-4
U_M, W_M = 0.50, 1.30


def _time(end_s: float) -> np.ndarray:
    return np.arange(int(round(end_s / DT_S))) * DT_S


# ----------------------------------------------------------------------------
# contact_loss
# ----------------------------------------------------------------------------


def test_contact_loss_intervals_shares_and_margin():
    t = _time(1.0)
    f = np.full((t.size, 3), 100.0)
    f[1000:1500, 0] = 0.0  # [0.1, 0.15)
    f[3000:3010, 0] = 0.0  # [0.3, 0.301)
    f[2000:2500, 1] = 40.0  # unloaded to 40 %, never lost
    f[9900:, 2] = 0.0  # lost until the end of the record: [0.99, 1.0)
    loss = contact_loss(t, f, static_force_n=[100.0, 100.0, 100.0])
    np.testing.assert_allclose(loss.intervals_s[0], [[0.1, 0.15], [0.3, 0.301]], atol=1e-12)
    assert loss.intervals_s[1].shape == (0, 2)
    np.testing.assert_allclose(loss.intervals_s[2], [[0.99, 1.0]], atol=1e-12)
    np.testing.assert_allclose(loss.loss_share, [0.051, 0.0, 0.01], atol=1e-12)
    assert loss.loss_share_any == pytest.approx(0.061, abs=1e-12)
    np.testing.assert_allclose(loss.min_force_n, [0.0, 40.0, 0.0])
    np.testing.assert_allclose(loss.margin, [0.0, 0.4, 0.0])
    assert loss.margin_min == 0.0 and loss.any_loss
    assert np.array_equal(loss.in_contact, f > 0)


def test_static_force_default_is_first_sample_and_said_so():
    t = _time(0.01)
    f = np.full((t.size, 2), 50.0)
    f[40:, 1] = 25.0
    loss = contact_loss(t, f)
    np.testing.assert_allclose(loss.margin, [1.0, 0.5])
    assert any("first sample" in n for n in loss.notes)


def test_no_image_is_not_contact_loss_and_margin_per_coverage():
    """Zero force under zero coverage (the non-image band) is not loss; a spring whose coverage halves
    and whose force halves with it keeps margin 1."""
    t = _time(0.1)
    c = np.ones((t.size, 2))
    c[200:300, :] = 0.0
    c[500:, 1] = 0.5
    f = 80.0 * c
    f[700:720, 0] = 0.0  # a real loss under image
    loss = contact_loss(t, f, coverage=c)
    assert not loss.lost[200:300].any()
    np.testing.assert_allclose(loss.intervals_s[0], [[0.07, 0.072]], atol=1e-12)
    assert loss.intervals_s[1].shape == (0, 2)
    np.testing.assert_allclose(loss.margin, [0.0, 1.0], atol=1e-12)
    without = contact_loss(t, f)  # without coverage the band counts as loss
    assert without.lost[200:300].all()


def test_non_uniform_sampling_weights_by_duration():
    t = np.array([0.0, 0.1, 0.3, 0.4])  # durations 0.1, 0.2, 0.1, 0.1 (last = previous step)
    f = np.array([[1.0], [0.0], [1.0], [1.0]])
    loss = contact_loss(t, f)
    assert loss.loss_share[0] == pytest.approx(0.2 / 0.5)
    np.testing.assert_allclose(loss.intervals_s[0], [[0.1, 0.3]])


@pytest.mark.parametrize(
    "t, f, word",
    [
        (_time(0.001), -np.ones((10, 2)), "never pulls"),
        (_time(0.001), np.full((10, 2), math.nan), "NaN"),
        (_time(0.001), np.ones((9, 2)), "shape"),
        (np.array([0.0, 0.2, 0.1]), np.ones((3, 1)), "increasing"),
        (np.array([0.0]), np.ones((1, 1)), "at least 2"),
    ],
)
def test_contact_loss_bad_input_is_one_line(t, f, word):
    with pytest.raises(BouncingError, match=word) as err:
        contact_loss(t, f)
    assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------
# predicted print and stripes
# ----------------------------------------------------------------------------


def _solid_plate(n_rows=40, n_cols=24):
    return load_plate_image(np.ones((n_rows, n_cols)), U_M, W_M)  # ds = 12.5 mm, dy = 54.2 mm


def test_contact_loss_prints_a_white_stripe_at_the_right_s():
    """Spring 1 of 4 loses contact during [50, 70) ms at 12.5 m/s: web positions s in [0.625, 0.875) m,
    strip rows 50..69, only in spring 1's columns (6..11)."""
    plate = _solid_plate()
    y, dy = nip_spring_positions_m(W_M, 4)
    v = 12.5
    t = _time(0.2)
    contact = np.ones((t.size, 4), dtype=bool)
    contact[500:700, 1] = False
    pp = predicted_print(plate, t, contact, v, y, dy)
    assert pp.print_coverage.shape == (200, 24) and pp.length_m == pytest.approx(v * 0.2)
    np.testing.assert_array_equal(pp.column_spring, np.repeat(np.arange(4), 6))
    expected = np.ones((200, 24))
    expected[50:70, 6:12] = 0.0
    np.testing.assert_allclose(pp.print_coverage, expected, atol=1e-12)
    stats = stripe_statistics(pp, plate)
    assert stats.stripe_count == 1
    np.testing.assert_allclose(stats.stripes_s_m, [[0.625, 0.875]], atol=1e-12)
    assert stats.widest_stripe_m == pytest.approx(0.25)
    assert stats.image_area_lost_share == pytest.approx(20 * 6 / (200 * 24))


def test_loss_shorter_than_a_row_prints_partly():
    """Loss during [50.5, 51.5) ms: rows 50 and 51 each lose half their passage time."""
    plate = _solid_plate()
    y, dy = nip_spring_positions_m(W_M, 4)
    t = _time(0.1)
    contact = np.ones((t.size, 4), dtype=bool)
    contact[505:515, :] = False
    pp = predicted_print(plate, t, contact, 12.5, y, dy)
    np.testing.assert_allclose(pp.contact_fraction[50:52], 0.5, atol=1e-9)
    np.testing.assert_allclose(np.delete(pp.contact_fraction, [50, 51], axis=0), 1.0, atol=1e-9)
    stats = stripe_statistics(pp, plate)
    assert stats.stripe_count == 1 and stats.widest_stripe_m == pytest.approx(0.025)
    assert stats.image_area_lost_share == pytest.approx(1.0 / pp.n_rows, rel=1e-9)


def test_strip_shows_the_plate_periodically_with_t0():
    plate = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    t = _time(0.2)
    v = 700 / 60
    t0 = -0.013  # row 0 passed 13 ms before the record started
    pp = predicted_print(plate, t, np.ones((t.size, 8), dtype=bool), v, y, dy, t0_s=t0)
    k0 = int(np.ceil(v * (t[0] - t0) / plate.ds_m))
    assert pp.s_start_m == pytest.approx(k0 * plate.ds_m)
    np.testing.assert_array_equal(pp.plate_rows, np.mod(k0 + np.arange(pp.n_rows), plate.n_rows))
    np.testing.assert_array_equal(pp.print_coverage, pp.plate_coverage)
    stats = stripe_statistics(pp, plate)
    assert stats.stripe_count == 0 and stats.widest_stripe_m == 0.0 and stats.image_area_lost_share == 0.0


def test_band_unloading_prints_no_stripe_when_coverage_is_given():
    """A simulation's zero force in the non-image band is not loss: the predicted print is the plate."""
    plate = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    v = 700 / 60
    t = _time(0.2)
    c = coverage_function(plate, v, y, dy)(t)
    f = 120.0 * c  # a force proportional to coverage: zero exactly in the band
    loss = contact_loss(t, f, coverage=c)
    assert not loss.any_loss
    pp = predicted_print(plate, t, loss.in_contact, v, y, dy)
    assert stripe_statistics(pp, plate).stripe_count == 0


def test_stripe_statistics_on_arrays():
    plate = np.ones((100, 10))
    plate[:, 0] = 0.0  # a non-image column
    plate[60:62, :] = 0.0  # a non-image band splits stripes
    printed = plate.copy()
    printed[10:13, 2:5] = 0.0  # stripe 1: 3 rows
    printed[55:60, :] = 0.5  # stripe 2: 5 rows half printed ...
    printed[62:70, 8] = 0.0  # ... the band splits it: stripe 3, 8 rows
    printed[80:90, 0] = 0.0  # no image there: not a stripe
    stats = stripe_statistics(printed, plate, ds_m=0.002, s_start_m=1.0)
    assert stats.stripe_count == 3
    np.testing.assert_allclose(stats.stripes_s_m, [[1.020, 1.026], [1.110, 1.120], [1.124, 1.140]], atol=1e-12)
    assert stats.widest_stripe_m == pytest.approx(0.016)
    lost = 9 + 5 * 9 * 0.5 + 8
    assert stats.image_area_lost_share == pytest.approx(lost / plate.sum())
    assert stats.lost_length_share == pytest.approx(16 / 100)
    with pytest.raises(BouncingError, match="ds_m"):
        stripe_statistics(printed, plate)
    with pytest.raises(BouncingError, match="shape"):
        stripe_statistics(printed, plate[:50], ds_m=0.002)


def test_predicted_print_bad_input():
    plate = _solid_plate()
    y, dy = nip_spring_positions_m(W_M, 4)
    t = _time(0.01)
    ok = np.ones((t.size, 4), dtype=bool)
    with pytest.raises(BouncingError, match="speed"):
        predicted_print(plate, t, ok, 0.0, y, dy)
    with pytest.raises(BouncingError, match="springs"):
        predicted_print(plate, t, ok[:, :3], 12.5, y, dy)
    with pytest.raises(BouncingError, match="shorter than one image row"):
        predicted_print(plate, t[:3], ok[:3], 12.5, y, dy)


# ----------------------------------------------------------------------------
# plots (smoke: they draw what they are given and return a figure)
# ----------------------------------------------------------------------------


def test_plate_and_print_plots(tmp_path):
    from flexmbs.app.plots import plot_bounce_map, plot_plate_and_print, save_figure

    plate = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    t = _time(0.15)
    contact = np.ones((t.size, 8), dtype=bool)
    contact[400:420, 2:5] = False
    pp = predicted_print(plate, t, contact, 700 / 60, y, dy)
    stats = stripe_statistics(pp, plate)
    fig = plot_plate_and_print(plate.coverage, pp.print_coverage, plate.repeat_m, plate.width_m, pp.ds_m,
                               pp.s_start_m, lost_mask=pp.lost_mask, stripes_s_m=stats.stripes_s_m)
    assert len(fig.axes) == 2
    paths = save_figure(fig, tmp_path, "print")
    assert all(p.stat().st_size > 0 for p in paths)
    fig2 = plot_bounce_map(t, contact, y, dy)
    assert len(fig2.axes) >= 1
    save_figure(fig2, tmp_path, "bounce")
