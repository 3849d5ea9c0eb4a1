"""Plate images and their mapping onto the nip springs (flexmbs.models.print_image).

Times are checked to one sample of the simulation step (1e-4 s) or exactly where
the mapping is exact; coverages of synthetic images exactly (up to round-off),
PNG grey levels to 1/255 (8-bit quantisation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.models.contact import nip_spring_positions_m
from flexmbs.models.print_image import (
    DEFAULT_IMAGE_BAND_S_M,
    PlateImage,
    PrintImageError,
    coverage_at,
    coverage_function,
    default_plate_image,
    load_plate_image,
    make_default_plate_image,
    speed_m_per_s_from_m_min,
    spring_coverage_table,
)

U_M, W_M = 0.50, 1.30
STEP_S = 1e-4


def _one_line(err) -> None:
    assert "\n" not in str(err.value) and str(err.value)


# ----------------------------------------------------------------------------
# the default image
# ----------------------------------------------------------------------------


def test_default_image_loads_and_has_its_band():
    img = default_plate_image()
    assert isinstance(img, PlateImage) and img.source == "default"
    assert img.coverage.shape == (400, 260)
    assert (img.repeat_m, img.width_m) == (U_M, W_M)
    assert img.coverage.min() == 0.0 and img.coverage.max() == 1.0
    empty_rows = np.flatnonzero(img.coverage.max(axis=1) == 0.0)  # rows with no image at all
    s_lo, s_hi = empty_rows[0] * img.ds_m, (empty_rows[-1] + 1) * img.ds_m
    assert np.all(np.diff(empty_rows) == 1)  # one band
    assert (s_lo, s_hi) == pytest.approx(DEFAULT_IMAGE_BAND_S_M, abs=1e-12)
    assert s_hi - s_lo == pytest.approx(0.015, abs=1e-12)
    rest = np.delete(img.coverage, empty_rows, axis=0)
    assert 0.6 < rest.mean() < 1.0  # mostly image area
    partial = (img.coverage > 0.02) & (img.coverage < 0.98)
    assert partial.any()  # anti-aliased text edges give grey levels


def test_default_image_is_reproducible(tmp_path):
    """The shipped PNG is what make_default_plate_image draws (text rendering may differ slightly between
    matplotlib versions: compare the mean coverage to 0.5 % and most pixels exactly)."""
    path = make_default_plate_image(tmp_path / "plate.png")
    new = load_plate_image(path, U_M, W_M).coverage
    shipped = default_plate_image().coverage
    assert abs(new.mean() - shipped.mean()) < 0.005
    assert np.mean(new == shipped) > 0.97


def test_default_image_at_other_repeat_stretches():
    img = default_plate_image(repeat_m=0.6, width_m=1.0)
    assert img.ds_m == pytest.approx(0.6 / 400) and img.dy_m == pytest.approx(1.0 / 260)


# ----------------------------------------------------------------------------
# mapping onto the springs
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3, 8, 17])
def test_uniform_image_gives_uniform_coverage(n):
    y, dy = nip_spring_positions_m(W_M, n)
    img = load_plate_image(np.full((10, 13), 0.7), U_M, W_M)
    np.testing.assert_allclose(coverage_at(img, [0.0, 0.123, 0.49], y, dy), 0.7, rtol=1e-13)


def test_column_only_image_loads_only_the_springs_under_it():
    """Image only in y in [0.1, 0.3) m: with 8 shares of 0.1625 m, spring 4 ([0, 0.1625)) is covered on
    0.0625 m, spring 5 ([0.1625, 0.325)) on 0.1375 m, the others not at all."""
    cov = np.zeros((50, 130))  # dy = 10 mm, columns from -0.65 m
    cols = slice(int(round((0.1 + 0.65) / 0.01)), int(round((0.3 + 0.65) / 0.01)))
    cov[:, cols] = 1.0
    img = load_plate_image(cov, U_M, W_M)
    y, dy = nip_spring_positions_m(W_M, 8)
    c = coverage_at(img, 0.2, y, dy)
    expected = np.zeros(8)
    expected[4] = 0.0625 / 0.1625
    expected[5] = 0.1375 / 0.1625
    np.testing.assert_allclose(c, expected, atol=1e-12)


@pytest.mark.parametrize("n", [1, 8, 13])
def test_total_coverage_width_independent_of_spring_count(n):
    """sum_i c_i dy_i is the covered width of the row, whatever n."""
    img = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, n)
    table = spring_coverage_table(img, y, dy)
    np.testing.assert_allclose(table @ dy, img.coverage.mean(axis=1) * W_M, rtol=1e-12)


def test_shares_outside_the_print_width_count_as_non_image():
    img = load_plate_image(np.ones((4, 4)), U_M, W_M)
    c = coverage_at(img, 0.0, [0.65], [0.2])  # half of the share lies beyond the print edge
    assert c[0] == pytest.approx(0.5, rel=1e-12)


def test_coverage_is_periodic_in_the_repeat():
    img = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    s = np.linspace(0, U_M, 777, endpoint=False)
    np.testing.assert_array_equal(coverage_at(img, s, y, dy), coverage_at(img, s + 3 * U_M, y, dy))
    np.testing.assert_array_equal(coverage_at(img, s, y, dy), coverage_at(img, s - U_M, y, dy))


@pytest.mark.parametrize("speed_m_min", [100.0, 700.0])
def test_full_width_band_unloads_every_spring_at_the_right_time(speed_m_min):
    """With the default image at t0 = 0.2 s, every spring sees c = 0 first at t = t0 + s_band / v and last
    before t0 + s_band_end / v (within one sample of 1e-4 s), and once per revolution."""
    img = default_plate_image()
    v = speed_m_per_s_from_m_min(speed_m_min)
    y, dy = nip_spring_positions_m(W_M, 8)
    t0 = 0.2
    c = coverage_function(img, v, y, dy, t0_s=t0)
    t = t0 + np.arange(0, int(round(2.2 * U_M / v / STEP_S))) * STEP_S  # 2.2 revolutions
    cov = c(t)
    assert cov.shape == (t.size, 8)
    unloaded = np.all(cov == 0.0, axis=1)
    assert np.array_equal(unloaded, np.any(cov == 0.0, axis=1))  # all springs together
    starts = t[1:][np.diff(unloaded.astype(int)) == 1]
    ends = t[1:][np.diff(unloaded.astype(int)) == -1]
    s0, s1 = DEFAULT_IMAGE_BAND_S_M
    expected_starts = t0 + (s0 + np.arange(2) * U_M) / v
    expected_ends = t0 + (s1 + np.arange(2) * U_M) / v
    np.testing.assert_allclose(starts, expected_starts, atol=STEP_S)
    np.testing.assert_allclose(ends, expected_ends, atol=STEP_S)
    # the scalar path gives the same rows as the vectorised one
    for ti in t[::37]:
        np.testing.assert_array_equal(c(float(ti)), c(np.array([ti]))[0])


def test_contact_width_averages_along_s():
    """A contact width b shortens the zero-coverage band from 15 mm to 15 mm - b, keeps the mean over the
    repeat, and leaves a uniform image unchanged."""
    img = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    b = 0.004
    sharp = spring_coverage_table(img, y, dy)
    smooth = spring_coverage_table(img, y, dy, contact_width_m=b)
    np.testing.assert_allclose(smooth.mean(axis=0), sharp.mean(axis=0), rtol=1e-12)
    zero_rows = np.all(smooth == 0.0, axis=1).sum()
    assert zero_rows * img.ds_m == pytest.approx(0.015 - b, abs=img.ds_m)
    flat = load_plate_image(np.full((7, 5), 0.3), U_M, W_M)
    np.testing.assert_allclose(spring_coverage_table(flat, y, dy, contact_width_m=0.7), 0.3, rtol=1e-12)
    with pytest.raises(PrintImageError, match="contact width"):
        spring_coverage_table(img, y, dy, contact_width_m=-1.0)


def test_coverage_function_scalar_rows_are_read_only():
    img = default_plate_image()
    y, dy = nip_spring_positions_m(W_M, 8)
    row = coverage_function(img, 10.0, y, dy)(0.0)
    with pytest.raises(ValueError):
        row[0] = 0.5


# ----------------------------------------------------------------------------
# reading pictures
# ----------------------------------------------------------------------------


def test_png_grey_levels_and_alpha(tmp_path):
    import matplotlib.image as mpimg

    grey = np.zeros((6, 8, 4))
    grey[..., 3] = 1.0
    grey[:, :4, :3] = 0.0  # black: image
    grey[:, 4:6, :3] = 128 / 255  # mid grey
    grey[:, 6:, :3] = 1.0  # white: non-image
    grey[:2, 6:, :3] = 0.0
    grey[:2, 6:, 3] = 0.0  # transparent black counts as white
    path = tmp_path / "g.png"
    mpimg.imsave(path, grey)
    img = load_plate_image(path, U_M, W_M)
    np.testing.assert_allclose(img.coverage[:, :4], 1.0)
    np.testing.assert_allclose(img.coverage[:, 4:6], 1 - 128 / 255, atol=1 / 255)
    assert np.all(img.coverage[:, 6:] == 0.0)


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(PrintImageError, match="not found") as err:
        load_plate_image(tmp_path / "nope.png", U_M, W_M)
    _one_line(err)


def test_unreadable_file_is_one_line(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"this is not a picture\n" * 10)
    with pytest.raises(PrintImageError, match="cannot read") as err:
        load_plate_image(bad, U_M, W_M)
    _one_line(err)


@pytest.mark.parametrize(
    "arr, word",
    [
        (np.ones((3, 4, 3)), "2-D"),
        (np.ones(5), "2-D"),
        (np.ones((0, 4)), "empty"),
        (np.array([[0.5, math.nan]]), "NaN"),
        (np.array([[0.5, 1.5]]), r"\[0, 1\]"),
        ([["a", "b"]], "numeric"),
    ],
)
def test_bad_arrays_are_one_line(arr, word):
    with pytest.raises(PrintImageError, match=word) as err:
        load_plate_image(arr, U_M, W_M)
    _one_line(err)


@pytest.mark.parametrize("repeat, width", [(0.0, 1.3), (0.5, -1.0), (math.nan, 1.3)])
def test_bad_lengths(repeat, width):
    with pytest.raises(PrintImageError, match="positive length"):
        load_plate_image(np.ones((2, 2)), repeat, width)


# ----------------------------------------------------------------------------
# speed
# ----------------------------------------------------------------------------


def test_speed_conversion():
    assert speed_m_per_s_from_m_min(700) == pytest.approx(11.6666666667, rel=1e-10)


@pytest.mark.parametrize("bad", [0, 0.0, -100, math.nan, math.inf, "fast", None])
def test_bad_speed_is_one_line(bad):
    with pytest.raises(PrintImageError, match="print speed") as err:
        speed_m_per_s_from_m_min(bad)
    _one_line(err)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_coverage_function_rejects_bad_speed(bad):
    y, dy = nip_spring_positions_m(W_M, 2)
    with pytest.raises(PrintImageError, match="print speed"):
        coverage_function(default_plate_image(), bad, y, dy)
