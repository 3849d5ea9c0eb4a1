"""UFF 58 / CSV measurements: round trips, a file written by pyuff directly, bad files (one line)."""

import numpy as np
import pytest

from flexmbs.app.measurements import (MeasuredFRF, MeasurementError, band, read_csv, read_layout, read_uff, seed_layout,
                                      write_csv, write_layout, write_uff)


def _frf(kind="accelerance", node=3, direction="-x"):
    f = np.round(np.sort(np.random.default_rng(1).uniform(20.0, 400.0, 60)), 2)  # uneven spacing
    h = (1.0 + 0.3j) / (1.0 - (f / 120.0) ** 2 + 0.05j * f / 120.0)
    return MeasuredFRF(f, h, kind, 5, "+x", node, direction, "test point")


@pytest.mark.parametrize("binary", [False, True])
def test_uff_round_trip(tmp_path, binary):
    a, b = _frf(), _frf("mobility", 5, "+x")
    write_uff(tmp_path / "m.uff", [a, b], {"synthetic": True, "truth": {"k": 2.0}}, binary=binary)
    ms = read_uff(tmp_path / "m.uff")
    assert ms.synthetic and ms.metadata["truth"] == {"k": 2.0} and len(ms.frfs) == 2
    g = ms.find(3, "-x")
    np.testing.assert_allclose(g.freq_hz, a.freq_hz, rtol=5e-6)  # ASCII abscissa: 6 significant digits
    np.testing.assert_allclose(g.values, a.values, rtol=1e-10)
    assert (g.kind, g.reference_node, g.reference_direction) == ("accelerance", 5, "+x")
    assert ms.find(5, "+x").kind == "mobility" and ms.drive_points()[0].response_node == 5


def test_file_written_by_pyuff_directly(tmp_path):
    import pyuff

    f = np.linspace(10.0, 200.0, 96)
    h = 1e-3 * np.exp(1j * f / 50.0)
    d = pyuff.prepare_58(func_type=4, rsp_node=7, rsp_dir=3, ref_node=5, ref_dir=1, data=h, x=f, abscissa_spacing=1,
                         abscissa_min=10.0, abscissa_inc=2.0, num_pts=96, ord_data_type=6, abscissa_spec_data_type=18,
                         ordinate_spec_data_type=12, orddenom_spec_data_type=13, ordinate_axis_units_lab="g",
                         orddenom_axis_units_lab="N", binary=0)
    pyuff.UFF(str(tmp_path / "ext.uff")).write_sets([d], mode="add")
    ms = read_uff(tmp_path / "ext.uff")
    g = ms.frfs[0]
    assert not ms.synthetic and g.response_direction == "+z" and g.kind == "accelerance"
    np.testing.assert_allclose(g.freq_hz, 10.0 + 2.0 * np.arange(96))
    np.testing.assert_allclose(g.values, 9.80665 * h, rtol=1e-10)  # g -> m/s^2


def test_units_none_refused_unless_assumed(tmp_path):
    import pyuff

    d = pyuff.prepare_58(func_type=4, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1, data=np.ones(4) * 1j, x=np.arange(1.0, 5.0),
                         abscissa_spacing=0, ord_data_type=6, abscissa_spec_data_type=18, ordinate_spec_data_type=12,
                         orddenom_spec_data_type=13, binary=0)
    pyuff.UFF(str(tmp_path / "n.uff")).write_sets([d], mode="add")
    with pytest.raises(MeasurementError, match="units not stated"):
        read_uff(tmp_path / "n.uff")
    assert read_uff(tmp_path / "n.uff", assume_si=True).frfs[0].kind == "accelerance"


def test_bad_files_one_line(tmp_path):
    write_uff(tmp_path / "ok.uff", [_frf(), _frf(node=4)])
    data = (tmp_path / "ok.uff").read_bytes()
    cases = {"trunc.uff": (data[:-400], "truncated"), "tail.uff": (data + b"garbage\n", "trailing bytes"),
             "text.uff": (b"freq,re,im\n1,2,3\n", "not a universal file")}
    for name, (content, msg) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(MeasurementError, match=msg) as err:
            read_uff(tmp_path / name)
        assert "\n" not in str(err.value)
    (tmp_path / "dos.uff").write_bytes(data + b"\r\n\x1a\x00")  # tolerated quirk
    assert read_uff(tmp_path / "dos.uff").metadata["trailing_bytes_ignored"] == 4
    # a valid UFF without dataset 58 (only the 151 header)
    text = data.decode("ascii")
    (tmp_path / "h151.uff").write_text(text[: text.index("    -1\n", 10) + 7])
    with pytest.raises(MeasurementError, match="not dataset 58"):
        read_uff(tmp_path / "h151.uff")


def test_band_no_overlap():
    h = _frf()
    assert band(h, 100.0, 200.0).freq_hz.min() >= 100.0
    with pytest.raises(MeasurementError, match="points in the band 500-600 Hz"):
        band(h, 500.0, 600.0)


@pytest.mark.parametrize("form", ["real_imag", "mag_phase_deg", "mag_phase_rad"])
def test_csv_round_trip(tmp_path, form):
    a = _frf("receptance")
    write_csv(tmp_path / "a.csv", a, form, synthetic=True)
    ms = read_csv(tmp_path / "a.csv")
    g = ms.frfs[0]
    assert ms.synthetic and g.kind == "receptance" and g.key == a.key
    np.testing.assert_allclose(g.values, a.values, rtol=1e-12)


def test_kind_conversion():
    a = _frf("receptance")
    w = 2j * np.pi * a.freq_hz
    np.testing.assert_allclose(a.converted("accelerance").values, a.values * w**2)


def test_layout_round_trip(tmp_path):
    lay = seed_layout([-0.5, 0.0, 0.5])
    write_layout(tmp_path / "l.toml", lay)
    back = read_layout(tmp_path / "l.toml")
    assert back.points == lay.points
    assert back.point(2, "+x").sensor == "press_1_x" and back.sign(2, "-x") == -1.0
    assert back.point(102, "+z").roller == "anilox"
    (tmp_path / "bad.toml").write_text('[[point]]\nnode = 1\ndirection = "+q"\nroller = "press"\ny_m = 0.0\nsensor = "s"\n')
    with pytest.raises(MeasurementError, match="direction"):
        read_layout(tmp_path / "bad.toml")
