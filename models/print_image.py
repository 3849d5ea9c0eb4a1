"""Plate (print) images and the image coverage they give each nip spring over time.

Pure numpy (and matplotlib's image reader); no Exudyn.

Conventions
-----------
A :class:`PlateImage` is a 2-D array of *coverage* in [0, 1]: 1 where the plate
is raised (image area: it touches the anilox), 0 where it is recessed
(non-image area). Rows run along the plate repeat, ``s`` in ``[0, U)`` (row
``k`` covers ``k*ds <= s < (k+1)*ds``, ``ds = U / n_rows``); columns run across
the print width, ``y`` in ``[-W/2, W/2]`` measured from the centre of the print
width (column ``j`` covers ``-W/2 + j*dy <= y < -W/2 + (j+1)*dy``). In a PNG,
the top row is ``s = 0`` and the left column ``y = -W/2``; dark is image
(coverage = 1 - luminance, so grey levels give partial coverage; transparent
pixels count as white).

The web passes the nip at speed ``v``: at time ``t`` the plate row at
``s = v * (t - t0)`` (modulo ``U``) is in the nip. The coverage under nip spring
``i`` (centre ``y_i``, width share ``dy_i``, see
:func:`flexmbs.models.contact.nip_spring_positions_m`) is the mean coverage of
that row over ``[y_i - dy_i/2, y_i + dy_i/2]`` (parts of a share outside the
print width count as non-image); optionally also averaged along ``s`` over the
nip's contact width (``contact_width_m``, default 0: the row in the nip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = [
    "PrintImageError",
    "PlateImage",
    "CoverageFunction",
    "load_plate_image",
    "default_plate_image",
    "make_default_plate_image",
    "coverage_at",
    "coverage_function",
    "spring_coverage_table",
    "speed_m_per_s_from_m_min",
    "DEFAULT_IMAGE_PATH",
    "DEFAULT_IMAGE_REPEAT_M",
    "DEFAULT_IMAGE_WIDTH_M",
    "DEFAULT_IMAGE_BAND_S_M",
]


class PrintImageError(ValueError):
    """A plate image or print speed cannot be used (one-line message)."""


#: The default image, shipped as package data of flexmbs.models.
DEFAULT_IMAGE_PATH = "data/plate_default.png"
#: The plate repeat and print width the default image is drawn for (REFERENCE.md, seed 000 part).
DEFAULT_IMAGE_REPEAT_M = 0.50
DEFAULT_IMAGE_WIDTH_M = 1.30
#: Pixel grid of the default image: 400 rows (ds = 1.25 mm) x 260 columns (dy = 5 mm).
_DEFAULT_ROWS, _DEFAULT_COLS = 400, 260
#: The full-width non-image band of the default image, rows 240..251: s in [0.300, 0.315) m at U = 0.5 m.
_DEFAULT_BAND_ROWS = (240, 252)
DEFAULT_IMAGE_BAND_S_M = (
    _DEFAULT_BAND_ROWS[0] * DEFAULT_IMAGE_REPEAT_M / _DEFAULT_ROWS,
    _DEFAULT_BAND_ROWS[1] * DEFAULT_IMAGE_REPEAT_M / _DEFAULT_ROWS,
)


def _positive_length(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PrintImageError(f"{name} must be a positive length in m, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise PrintImageError(f"{name} must be a positive length in m, got {value!r}")
    return v


@dataclass(frozen=True)
class PlateImage:
    """Coverage of one plate repeat.

    Attributes
    ----------
    coverage
        (n_rows, n_cols) float array in [0, 1] (read-only); rows along the repeat
        ``s``, columns across the print width ``y`` (module docstring).
    repeat_m
        Plate repeat ``U`` (circumference of the plate cylinder with sleeve and plate) [m].
    width_m
        Print width ``W`` the columns span [m].
    source
        Where the image came from (file path, ``"array"`` or ``"default"``).
    """

    coverage: np.ndarray
    repeat_m: float
    width_m: float
    source: str = "array"

    @property
    def n_rows(self) -> int:
        return int(self.coverage.shape[0])

    @property
    def n_cols(self) -> int:
        return int(self.coverage.shape[1])

    @property
    def ds_m(self) -> float:
        """Row pitch along the repeat [m]."""
        return self.repeat_m / self.n_rows

    @property
    def dy_m(self) -> float:
        """Column pitch across the width [m]."""
        return self.width_m / self.n_cols

    @property
    def s_edges_m(self) -> np.ndarray:
        return np.arange(self.n_rows + 1) * self.ds_m

    @property
    def y_edges_m(self) -> np.ndarray:
        return -0.5 * self.width_m + np.arange(self.n_cols + 1) * self.dy_m

    @property
    def image_share(self) -> float:
        """Mean coverage of the plate (share of image area)."""
        return float(self.coverage.mean())


def _coverage_from_picture(arr: np.ndarray, what: str) -> np.ndarray:
    """Coverage (1 - luminance, alpha over white) of a picture array from an image reader."""
    a = np.asarray(arr)
    if a.dtype.kind in "ui":
        a = a.astype(float) / float(np.iinfo(a.dtype).max)
    elif a.dtype.kind == "f":
        a = a.astype(float)
    else:
        raise PrintImageError(f"{what}: unsupported pixel type {a.dtype}")
    if a.ndim == 2:
        lum = a
    elif a.ndim == 3 and a.shape[2] in (1, 2, 3, 4):
        ch = a.shape[2]
        if ch < 3:
            lum = a[..., 0]
        else:
            lum = 0.299 * a[..., 0] + 0.587 * a[..., 1] + 0.114 * a[..., 2]
            grey = (a[..., 0] == a[..., 1]) & (a[..., 1] == a[..., 2])
            lum = np.where(grey, a[..., 0], lum)  # exact for grey pixels: white stays exactly 0 coverage
        if ch in (2, 4):
            alpha = a[..., -1]
            lum = alpha * lum + (1.0 - alpha)
    else:
        raise PrintImageError(f"{what}: expected a grey, RGB or RGBA picture, got an array of shape {a.shape}")
    return 1.0 - lum


def load_plate_image(path_or_array, repeat_m: float, width_m: float) -> PlateImage:
    """A plate image from a picture file (PNG, ...) or a coverage array.

    Parameters
    ----------
    path_or_array
        A path to a picture (read with ``matplotlib.image.imread``; dark = image,
        white = non-image, grey = partial coverage), or a 2-D array of coverage
        in [0, 1] (1 = image), rows along the repeat, columns across the width.
    repeat_m, width_m
        The plate repeat ``U`` and the print width ``W`` the image spans [m].

    Raises
    ------
    PrintImageError
        Missing or unreadable file, wrong dimensions, NaN or out-of-range values,
        non-positive lengths (one-line message).
    """
    u = _positive_length(repeat_m, "plate repeat")
    w = _positive_length(width_m, "print width")
    if isinstance(path_or_array, (str, Path)):
        path = Path(path_or_array)
        what = f"plate image {path}"
        if not path.is_file():
            raise PrintImageError(f"plate image not found: {path}")
        import matplotlib.image as mpimg

        try:
            picture = mpimg.imread(path)
        except Exception as exc:  # noqa: BLE001 - any reader failure is "unreadable"
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise PrintImageError(f"cannot read plate image {path}: {reason}") from None
        cov = _coverage_from_picture(picture, what)
        source = str(path)
    else:
        what = "plate image array"
        try:
            cov = np.array(path_or_array, dtype=float)
        except (TypeError, ValueError):
            raise PrintImageError(f"{what}: not a numeric array") from None
        if cov.ndim != 2:
            raise PrintImageError(
                f"{what} must be 2-D coverage (rows along the repeat, columns across the width), got shape {cov.shape}"
            )
        source = "array"
    if cov.shape[0] < 1 or cov.shape[1] < 1:
        raise PrintImageError(f"{what} is empty (shape {cov.shape})")
    if not np.all(np.isfinite(cov)):
        raise PrintImageError(f"{what} contains NaN or infinite values")
    if source == "array" and (cov.min() < 0.0 or cov.max() > 1.0):
        raise PrintImageError(f"{what}: coverage must lie in [0, 1], got [{cov.min():g}, {cov.max():g}]")
    cov = np.clip(cov, 0.0, 1.0)
    cov.setflags(write=False)
    return PlateImage(coverage=cov, repeat_m=u, width_m=w, source=source)


def default_plate_image(repeat_m: float = DEFAULT_IMAGE_REPEAT_M, width_m: float = DEFAULT_IMAGE_WIDTH_M) -> PlateImage:
    """The shipped default plate image (``flexmbs/models/data/plate_default.png``).

    400 x 260 px, drawn for ``U = 0.5 m`` and ``W = 1.30 m`` (REFERENCE.md):
    mostly image area (solid areas, halftone patches, the knocked-out text
    "flexmbs"), and one full-width non-image band at ``s`` in
    ``DEFAULT_IMAGE_BAND_S_M`` = [0.300, 0.315) m (15 mm, the bounce trigger). Other
    ``repeat_m``/``width_m`` stretch the same picture.
    """
    ref = resources.files("flexmbs.models").joinpath(DEFAULT_IMAGE_PATH)
    with resources.as_file(ref) as path:
        img = load_plate_image(path, repeat_m, width_m)
    return PlateImage(coverage=img.coverage, repeat_m=img.repeat_m, width_m=img.width_m, source="default")


def _halftone(n_rows: int, n_cols: int, ink: int, period: int, slant: int) -> np.ndarray:
    """Binary slanted screen of coverage ``ink / period``: pixel (r, c) is inked where
    ``(c + slant * r) mod period < ink``. With ``gcd(slant, period) = 1`` every row and every
    column has exactly that coverage, so no single pixel row is empty (a pixel row is 1.25 mm
    of the default plate, far coarser than a real screen)."""
    r = np.arange(n_rows)[:, None]
    c = np.arange(n_cols)[None, :]
    return (((c + slant * r) % period) < ink).astype(float)


def _text_ink(text: str, n_rows: int, n_cols: int, fill: float = 0.9) -> np.ndarray:
    """Ink (0..1, anti-aliased) of ``text`` rendered with matplotlib's Agg canvas, bold, centred."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100.0
    fig = Figure(figsize=(n_cols / dpi, n_rows / dpi), dpi=dpi)
    fig.patch.set_facecolor("white")
    canvas = FigureCanvasAgg(fig)
    txt = fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=40, weight="bold",
                   family="DejaVu Sans", color="black")
    canvas.draw()
    ext = txt.get_window_extent(renderer=canvas.get_renderer())
    scale = min(fill * n_cols / ext.width, fill * n_rows / ext.height)
    txt.set_fontsize(40 * scale)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba(), dtype=float)[:n_rows, :n_cols] / 255.0
    lum = 0.299 * rgba[..., 0] + 0.587 * rgba[..., 1] + 0.114 * rgba[..., 2]
    return 1.0 - lum


def _default_coverage() -> np.ndarray:
    """The default image's coverage (before 8-bit quantisation)."""
    nr, nc = _DEFAULT_ROWS, _DEFAULT_COLS
    cov = np.ones((nr, nc))
    # rows 0-79 (s 0-100 mm): screen 0.6 | solid | screen 0.8
    cov[0:80, 0:90] = _halftone(80, 90, 3, 5, 2)
    cov[0:80, 180:260] = _halftone(80, 80, 4, 5, 2)
    # rows 80-199 (s 100-250 mm): solid with the text "flexmbs" knocked out (non-image)
    cov[80:200, :] = 1.0 - _text_ink("flexmbs", 120, nc)
    # rows 200-239 (s 250-300 mm): screen steps 0.6, 0.7, 0.8, 0.9
    for k, (ink, period, slant) in enumerate([(3, 5, 2), (7, 10, 3), (4, 5, 2), (9, 10, 3)]):
        cov[200:240, k * 65:(k + 1) * 65] = _halftone(40, 65, ink, period, slant)
    # rows 240-251 (s 300-315 mm): the full-width non-image band
    cov[_DEFAULT_BAND_ROWS[0]:_DEFAULT_BAND_ROWS[1], :] = 0.0
    # rows 252-399 (s 315-500 mm): solid with two screened patches (0.7, 0.9)
    cov[290:360, 30:110] = _halftone(70, 80, 7, 10, 3)
    cov[290:360, 150:230] = _halftone(70, 80, 9, 10, 3)
    return np.clip(cov, 0.0, 1.0)


def make_default_plate_image(path) -> Path:
    """Draw the default plate image and write it as an 8-bit grey PNG to ``path``.

    The shipped ``models/data/plate_default.png`` was made with this function
    (``python -c "from flexmbs.models.print_image import make_default_plate_image as m;
    m('models/data/plate_default.png')"``). Only matplotlib is used (its Agg
    canvas renders the text with its bundled DejaVu font).
    """
    import matplotlib.image as mpimg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lum8 = np.round((1.0 - _default_coverage()) * 255.0).astype(np.uint8)
    tmp = path.with_name(f".{path.name}.tmp")
    mpimg.imsave(tmp, np.repeat(lum8[:, :, None], 3, axis=2), format="png")
    tmp.replace(path)
    return path


def _check_springs(y_centres_m, width_shares_m) -> tuple[np.ndarray, np.ndarray]:
    y = np.atleast_1d(np.asarray(y_centres_m, dtype=float))
    dy = np.atleast_1d(np.asarray(width_shares_m, dtype=float))
    if y.ndim != 1 or y.shape != dy.shape or y.size == 0:
        raise PrintImageError(f"spring centres and width shares must be 1-D of equal length, got {y.shape} and {dy.shape}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(dy))) or np.any(dy <= 0):
        raise PrintImageError("spring centres must be finite and width shares positive")
    return y, dy


def _contact_width(contact_width_m) -> float:
    try:
        b = float(contact_width_m)
    except (TypeError, ValueError):
        b = math.nan
    if not math.isfinite(b) or b < 0:
        raise PrintImageError(f"nip contact width must be a length >= 0 m, got {contact_width_m!r}")
    return b


def _smooth_along_s(table: np.ndarray, ds: float, width_m: float) -> np.ndarray:
    """Periodic mean of the piecewise-constant rows over ``[s_k - b/2, s_k + b/2]`` around each row centre."""
    n = table.shape[0]
    repeat = n * ds
    edges = np.arange(n + 1) * ds
    cum = np.vstack([np.zeros((1, table.shape[1])), np.cumsum(table * ds, axis=0)])
    total = cum[-1]

    def integral(x):  # G(x) = int_0^x, periodic extension
        q = np.floor(x / repeat)
        r = x - q * repeat
        return q[:, None] * total[None, :] + np.column_stack(
            [np.interp(r, edges, cum[:, j]) for j in range(table.shape[1])]
        )

    centres = (np.arange(n) + 0.5) * ds
    return (integral(centres + 0.5 * width_m) - integral(centres - 0.5 * width_m)) / width_m


def spring_coverage_table(image: PlateImage, y_centres_m, width_shares_m, contact_width_m: float = 0.0) -> np.ndarray:
    """(n_rows, n_springs): the mean coverage of every image row under every spring's width share.

    ``contact_width_m`` > 0 also averages along ``s`` over the nip's contact width
    ``b`` (the strip of the plate in contact with the anilox at one moment; about
    ``2*sqrt(2*R_eff*d)``, 4 mm at 50 um overlap of the reference rollers), centred on
    each row; 0 (default) samples the row in the nip.
    """
    y, dy = _check_springs(y_centres_m, width_shares_m)
    b = _contact_width(contact_width_m)
    edges = image.y_edges_m
    lo = np.maximum(edges[:-1, None], (y - 0.5 * dy)[None, :])
    hi = np.minimum(edges[1:, None], (y + 0.5 * dy)[None, :])
    weights = np.clip(hi - lo, 0.0, None) / dy[None, :]  # (n_cols, n_springs)
    table = image.coverage @ weights
    if b > 0:
        table = _smooth_along_s(table, image.ds_m, b)
    table = np.clip(table, 0.0, 1.0)
    table[table < 1e-14] = 0.0  # round-off of the averaging must not turn "no image" into a tiny coverage
    table.setflags(write=False)
    return table


def _row_index(image_n_rows: int, repeat_m: float, s_m) -> np.ndarray:
    ds = repeat_m / image_n_rows
    k = np.floor(np.mod(np.asarray(s_m, dtype=float), repeat_m) / ds).astype(np.int64)
    return np.clip(k, 0, image_n_rows - 1)


def coverage_at(image: PlateImage, s_m, y_centres_m, width_shares_m, contact_width_m: float = 0.0) -> np.ndarray:
    """Coverage ``c_i(s)`` under each nip spring at web position ``s`` (periodic in ``U``).

    Returns shape ``(n_springs,)`` for a scalar ``s_m``, ``(len(s_m), n_springs)`` for an array.
    ``contact_width_m``: see :func:`spring_coverage_table`.
    """
    table = spring_coverage_table(image, y_centres_m, width_shares_m, contact_width_m)
    s = np.asarray(s_m, dtype=float)
    if not np.all(np.isfinite(s)):
        raise PrintImageError("web position s must be finite")
    return table[_row_index(image.n_rows, image.repeat_m, s)]


def speed_m_per_s_from_m_min(speed_m_min) -> float:
    """Print speed [m/min] (the API edge) to m/s; zero, negative or NaN speeds fail in one line."""
    try:
        v = float(speed_m_min)
    except (TypeError, ValueError):
        raise PrintImageError(f"print speed must be a positive number in m/min, got {speed_m_min!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise PrintImageError(f"print speed must be a positive number in m/min, got {speed_m_min!r}")
    return v / 60.0


class CoverageFunction:
    """``c(t)``: the coverage under every nip spring at time ``t`` (web position ``s = v (t - t0)``).

    ``c(t)`` for a scalar ``t`` returns a read-only ``(n_springs,)`` row of a
    precomputed table (O(1) lookup plus the row); an array ``t`` gives
    ``(len(t), n_springs)``. ``row_index(t)`` is the image row in the nip.
    """

    def __init__(self, image: PlateImage, speed_m_per_s: float, y_centres_m, width_shares_m, t0_s: float = 0.0,
                 contact_width_m: float = 0.0):
        v = float(speed_m_per_s) if np.ndim(speed_m_per_s) == 0 else math.nan
        if not math.isfinite(v) or v <= 0:
            raise PrintImageError(f"print speed must be a positive number in m/s, got {speed_m_per_s!r}")
        t0 = float(t0_s)
        if not math.isfinite(t0):
            raise PrintImageError(f"t0_s must be finite, got {t0_s!r}")
        self.image = image
        self.speed_m_per_s = v
        self.t0_s = t0
        self.contact_width_m = _contact_width(contact_width_m)
        self.table = spring_coverage_table(image, y_centres_m, width_shares_m, self.contact_width_m)
        self.n_springs = self.table.shape[1]
        self._n_rows = image.n_rows
        self._u = image.repeat_m
        self._ds = image.ds_m

    def row_index(self, t_s):
        """Image row in the nip at ``t_s`` (int for a scalar, int array for an array)."""
        if np.ndim(t_s) == 0:
            k = int(((self.speed_m_per_s * (float(t_s) - self.t0_s)) % self._u) / self._ds)
            return k if k < self._n_rows else self._n_rows - 1
        return _row_index(self._n_rows, self._u, self.speed_m_per_s * (np.asarray(t_s, dtype=float) - self.t0_s))

    def web_position_m(self, t_s):
        """Unrolled web position ``s = v (t - t0)`` [m]."""
        return self.speed_m_per_s * (np.asarray(t_s, dtype=float) - self.t0_s)

    def __call__(self, t_s):
        return self.table[self.row_index(t_s)]


def coverage_function(image: PlateImage, speed_m_per_s: float, y_centres_m, width_shares_m,
                      t0_s: float = 0.0, contact_width_m: float = 0.0) -> CoverageFunction:
    """The callable ``c(t) -> array(n_springs)`` for a plate image passing the nip at ``speed_m_per_s``.

    ``s = v (t - t0_s)``: at ``t = t0_s`` row 0 (``s = 0``) is in the nip. The speed is
    in m/s here; convert user input with :func:`speed_m_per_s_from_m_min`.
    ``contact_width_m``: averaging along ``s`` over the nip contact width, see
    :func:`spring_coverage_table` (0: the row in the nip).
    """
    return CoverageFunction(image, speed_m_per_s, y_centres_m, width_shares_m, t0_s, contact_width_m)
