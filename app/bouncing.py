"""Bouncing: contact loss of the nip springs, and the print it predicts (pure numpy).

Input is what a colour-unit simulation gives: the nip force of every spring over
time, ``force_n`` of shape ``(n_t, n_springs)`` (compressive, ``>= 0``, exactly
``0`` while the rollers are apart: :mod:`flexmbs.models.contact`), and the
print speed.

Time sampling. Each sample ``i`` stands for ``[t_i, t_{i+1})``; the last one for
``[t_{n-1}, t_{n-1} + dt_last)`` with the last step ``dt_last``. Shares of time
and contact fractions are weighted by these durations (sample-and-hold), so a
non-uniform record is handled too.

Contact loss. Spring ``i`` has lost contact at a sample where its force is
exactly zero *and* there is image under it. Where the coverage under a spring is
zero (the non-image band) the force is zero by the law but there is nothing to
print and nothing to lose: give ``coverage`` (the ``c(t)`` the simulation used)
so that such samples are not counted as loss.

The predicted print is the *full strip*: the web as it leaves the nip, unrolled
over all the repeats that passed during the record (length ``v * T``), on the
plate image's row pitch ``ds``. Strip row ``k`` covers web positions
``[s_start + k ds, s_start + (k+1) ds)`` with ``s = v (t - t0)`` and shows the
plate row ``k mod n_rows``; it passed the nip during ``[t0 + s/v, t0 + (s+ds)/v)``.
Its printed coverage is the plate's coverage times the fraction of that time
window in which the spring covering that column was in contact (image areas
print white where contact was lost; a loss shorter than a row gives a grey,
partly printed row). Plots may show the strip whole or cut it into repeats.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexmbs.models.print_image import PlateImage

__all__ = [
    "BouncingError",
    "ContactLoss",
    "PredictedPrint",
    "StripeStatistics",
    "contact_loss",
    "predicted_print",
    "stripe_statistics",
]


class BouncingError(ValueError):
    """Bouncing analysis input is inconsistent (one-line message)."""


def _check_time(time_s) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise BouncingError(f"time_s must be 1-D with at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise BouncingError("time_s contains NaN or infinite values")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise BouncingError("time_s must be strictly increasing")
    durations = np.append(dt, dt[-1])
    return t, durations


def _check_2d(name: str, a, n_t: int, dtype=float) -> np.ndarray:
    arr = np.asarray(a, dtype=dtype)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != n_t:
        raise BouncingError(f"{name} must have shape (n_t={n_t}, n_springs), got {np.shape(a)}")
    return arr


def _runs(mask: np.ndarray) -> np.ndarray:
    """(k, 2) start and stop (exclusive) indices of the runs of True in a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.column_stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)])


@dataclass
class ContactLoss:
    """Contact loss per nip spring.

    Attributes
    ----------
    time_s
        (n_t,) sample times.
    lost
        (n_t, n_springs) bool: force exactly 0 where there is image under the spring.
    intervals_s
        Per spring, a (k, 2) array of ``[t_start, t_end)`` of each loss (sample-and-hold).
    loss_share
        (n_springs,) share of the record's time each spring had lost contact.
    loss_share_any
        Share of time at least one spring had lost contact.
    min_force_n, static_force_n
        (n_springs,) minimum force over the record and the static (reference) force.
    margin
        (n_springs,) minimum of ``F/F_static`` over the record (1: never unloaded,
        0: lost contact). With ``coverage`` given, the force per unit coverage is
        compared (``(F/c) / (F_static/c_static)`` over samples with ``c > 0``), so a
        low-coverage image area is not mistaken for unloading; NaN where the static
        force (or coverage) is zero.
    margin_min
        Smallest ``margin`` over the springs (NaN if none is defined).
    """

    time_s: np.ndarray
    lost: np.ndarray
    intervals_s: list[np.ndarray]
    loss_share: np.ndarray
    loss_share_any: float
    min_force_n: np.ndarray
    static_force_n: np.ndarray
    margin: np.ndarray
    margin_min: float
    notes: list[str] = field(default_factory=list)

    @property
    def in_contact(self) -> np.ndarray:
        """(n_t, n_springs) bool: ``~lost`` (no-image samples count as in contact: nothing to print)."""
        return ~self.lost

    @property
    def any_loss(self) -> bool:
        return bool(self.lost.any())


def contact_loss(time_s, force_n, coverage=None, static_force_n=None) -> ContactLoss:
    """Contact-loss intervals, shares and margins of the nip springs.

    Parameters
    ----------
    time_s
        (n_t,) strictly increasing sample times [s].
    force_n
        (n_t, n_springs) compressive nip forces [N], ``>= 0``; contact is lost where a force is exactly 0.
    coverage
        Optional (n_t, n_springs) image coverage the simulation used; samples with
        ``coverage == 0`` are not contact loss (no image there).
    static_force_n
        (n_springs,) reference force for the margin; None: the first sample (a
        simulation starting from the static preload), stated in ``notes``.
    """
    t, durations = _check_time(time_s)
    f = _check_2d("force_n", force_n, t.size)
    if not np.all(np.isfinite(f)):
        raise BouncingError("force_n contains NaN or infinite values")
    if np.any(f < 0):
        raise BouncingError(f"nip forces must be >= 0 (the law never pulls), got min {f.min():g} N")
    notes: list[str] = []
    image = np.ones_like(f, dtype=bool)
    c = None
    if coverage is not None:
        c = _check_2d("coverage", coverage, t.size)
        if c.shape != f.shape or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
            raise BouncingError(f"coverage must have shape {f.shape} with values in [0, 1]")
        image = c > 0
    lost = (f == 0.0) & image
    total = float(durations.sum())
    intervals = []
    t_end = np.append(t[1:], t[-1] + durations[-1])
    for i in range(f.shape[1]):
        r = _runs(lost[:, i])
        intervals.append(np.column_stack([t[r[:, 0]], t_end[r[:, 1] - 1]]) if r.size else np.zeros((0, 2)))
    loss_share = (lost * durations[:, None]).sum(axis=0) / total
    loss_share_any = float((lost.any(axis=1) * durations).sum() / total)
    if static_force_n is None:
        f_static = f[0].copy()
        notes.append("static force taken as the first sample")
    else:
        f_static = np.asarray(static_force_n, dtype=float).reshape(-1)
        if f_static.size != f.shape[1] or not np.all(np.isfinite(f_static)) or np.any(f_static < 0):
            raise BouncingError(f"static_force_n must be {f.shape[1]} finite values >= 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        if c is None:
            ratio = f / f_static[None, :]
            margin = np.where(f_static > 0, ratio.min(axis=0), np.nan)
        else:
            c_static = c[0]
            per_cov = np.where(image, f / np.where(image, c, 1.0), np.inf)
            ref = np.where(c_static > 0, f_static / np.where(c_static > 0, c_static, 1.0), 0.0)
            m = per_cov.min(axis=0) / ref
            margin = np.where((ref > 0) & image.any(axis=0), m, np.nan)
    margin_min = float(np.nanmin(margin)) if np.any(np.isfinite(margin)) else float("nan")
    return ContactLoss(
        time_s=t,
        lost=lost,
        intervals_s=intervals,
        loss_share=loss_share,
        loss_share_any=loss_share_any,
        min_force_n=f.min(axis=0),
        static_force_n=f_static,
        margin=margin,
        margin_min=margin_min,
        notes=notes,
    )


@dataclass
class PredictedPrint:
    """The predicted print as a full strip (module docstring).

    Attributes
    ----------
    print_coverage
        (n_strip, n_cols) printed coverage (0 = white).
    plate_coverage
        (n_strip, n_cols) the plate unrolled onto the same rows (the print with full contact).
    contact_fraction
        (n_strip, n_springs) share of each row's passage time each spring was in contact.
    plate_rows
        (n_strip,) plate row shown by each strip row.
    column_spring
        (n_cols,) the spring whose width share covers each image column.
    s_start_m, ds_m
        Web position of the strip's first row start, and the row pitch [m].
    repeat_m, width_m, speed_m_per_s
        Plate repeat, print width, print speed.
    """

    print_coverage: np.ndarray
    plate_coverage: np.ndarray
    contact_fraction: np.ndarray
    plate_rows: np.ndarray
    column_spring: np.ndarray
    s_start_m: float
    ds_m: float
    repeat_m: float
    width_m: float
    speed_m_per_s: float

    @property
    def n_rows(self) -> int:
        return int(self.print_coverage.shape[0])

    @property
    def length_m(self) -> float:
        return self.n_rows * self.ds_m

    @property
    def s_edges_m(self) -> np.ndarray:
        return self.s_start_m + np.arange(self.n_rows + 1) * self.ds_m

    @property
    def lost_mask(self) -> np.ndarray:
        """(n_strip, n_cols) bool: image area that printed less than the plate would."""
        return (self.plate_coverage - self.print_coverage) > 1e-12


def _column_springs(image: PlateImage, y_centres, shares) -> np.ndarray:
    y = np.asarray(y_centres, dtype=float).reshape(-1)
    dy = np.asarray(shares, dtype=float).reshape(-1)
    if y.size == 0 or y.shape != dy.shape or not (np.all(np.isfinite(y)) and np.all(dy > 0)):
        raise BouncingError("spring centres and width shares must be 1-D of equal length, shares > 0")
    yc = 0.5 * (image.y_edges_m[:-1] + image.y_edges_m[1:])
    inside = (yc[:, None] >= (y - 0.5 * dy)[None, :]) & (yc[:, None] < (y + 0.5 * dy)[None, :])
    nearest = np.argmin(np.abs(yc[:, None] - y[None, :]), axis=1)
    return np.where(inside.any(axis=1), np.argmax(inside, axis=1), nearest)


def predicted_print(image: PlateImage, time_s, in_contact, speed_m_per_s: float, y_centres, shares,
                    t0_s: float = 0.0) -> PredictedPrint:
    """The predicted print strip from per-spring contact over time.

    Parameters
    ----------
    image
        The plate image the simulation used.
    time_s
        (n_t,) strictly increasing sample times [s].
    in_contact
        (n_t, n_springs) bool (e.g. :attr:`ContactLoss.in_contact`).
    speed_m_per_s
        Print speed [m/s] (> 0).
    y_centres, shares
        Spring centres and width shares [m] (:func:`flexmbs.models.contact.nip_spring_positions_m`).
    t0_s
        Time at which web position ``s = 0`` (plate row 0) was in the nip (as in
        :func:`flexmbs.models.print_image.coverage_function`).
    """
    t, durations = _check_time(time_s)
    contact = _check_2d("in_contact", in_contact, t.size).astype(float)
    v = float(speed_m_per_s)
    if not np.isfinite(v) or v <= 0:
        raise BouncingError(f"print speed must be > 0 m/s, got {speed_m_per_s!r}")
    col_spring = _column_springs(image, y_centres, shares)
    if contact.shape[1] != np.asarray(shares).size:
        raise BouncingError(f"in_contact has {contact.shape[1]} springs, shares {np.asarray(shares).size}")
    ds = image.ds_m
    knots = np.append(t, t[-1] + durations[-1])
    cum = np.vstack([np.zeros((1, contact.shape[1])), np.cumsum(contact * durations[:, None], axis=0)])
    s_first = v * (knots[0] - t0_s)
    s_last = v * (knots[-1] - t0_s)
    k0 = int(np.ceil(s_first / ds - 1e-9))
    k1 = int(np.floor(s_last / ds + 1e-9))
    if k1 <= k0:
        raise BouncingError(f"the record ({knots[-1] - knots[0]:g} s) is shorter than one image row ({ds / v:g} s)")
    k = np.arange(k0, k1)
    ta = t0_s + k * ds / v
    tb = t0_s + (k + 1) * ds / v
    frac = np.empty((k.size, contact.shape[1]))
    for i in range(contact.shape[1]):
        frac[:, i] = (np.interp(tb, knots, cum[:, i]) - np.interp(ta, knots, cum[:, i])) / (tb - ta)
    frac = np.clip(frac, 0.0, 1.0)
    plate_rows = np.mod(k, image.n_rows)
    plate_strip = np.asarray(image.coverage)[plate_rows]
    printed = plate_strip * frac[:, col_spring]
    return PredictedPrint(
        print_coverage=printed,
        plate_coverage=plate_strip,
        contact_fraction=frac,
        plate_rows=plate_rows,
        column_spring=col_spring,
        s_start_m=k0 * ds,
        ds_m=ds,
        repeat_m=image.repeat_m,
        width_m=image.width_m,
        speed_m_per_s=v,
    )


@dataclass
class StripeStatistics:
    """White stripes in a predicted print.

    Attributes
    ----------
    image_area_lost_share
        Share of the image area (coverage-weighted) that did not print.
    stripe_count
        Number of stripes: runs of consecutive strip rows (along ``s``) in which
        some image area did not print (a row with no image cannot show loss, so a
        non-image row splits a stripe).
    stripes_s_m
        (stripe_count, 2) ``[s_start, s_end)`` of each stripe [m].
    widest_stripe_m
        Length along ``s`` of the widest stripe [m] (0 if none).
    lost_length_share
        Share of the strip's length covered by stripes.
    """

    image_area_lost_share: float
    stripe_count: int
    stripes_s_m: np.ndarray
    widest_stripe_m: float
    lost_length_share: float

    def as_dict(self) -> dict:
        return {
            "image_area_lost_share": self.image_area_lost_share,
            "stripe_count": self.stripe_count,
            "widest_stripe_m": self.widest_stripe_m,
            "lost_length_share": self.lost_length_share,
            "stripes_s_m": self.stripes_s_m.tolist(),
        }


def stripe_statistics(predicted, plate, ds_m: float | None = None, s_start_m: float = 0.0,
                      tol: float = 1e-12) -> StripeStatistics:
    """Share of image area lost, stripe count and widest stripe of a predicted print.

    Parameters
    ----------
    predicted
        A :class:`PredictedPrint`, or a 2-D printed-coverage array (rows along ``s``).
    plate
        The :class:`PlateImage` (unrolled onto the predicted rows) or a 2-D array of
        the plate coverage on the same rows as ``predicted``.
    ds_m, s_start_m
        Row pitch and first row start [m]; needed with arrays (taken from a
        :class:`PredictedPrint` otherwise).
    tol
        A pixel is lost where it printed more than ``tol`` less than the plate.
    """
    if isinstance(predicted, PredictedPrint):
        printed = predicted.print_coverage
        ds = predicted.ds_m
        s0 = predicted.s_start_m
        rows = predicted.plate_rows
    else:
        printed = np.asarray(predicted, dtype=float)
        if ds_m is None or not np.isfinite(ds_m) or ds_m <= 0:
            raise BouncingError("stripe_statistics on arrays needs the row pitch ds_m > 0")
        ds, s0 = float(ds_m), float(s_start_m)
        rows = None
    if printed.ndim != 2:
        raise BouncingError(f"predicted print must be 2-D, got shape {printed.shape}")
    if isinstance(plate, PlateImage):
        if rows is None:
            rows = np.mod(np.round(s0 / ds).astype(int) + np.arange(printed.shape[0]), plate.n_rows)
        ref = np.asarray(plate.coverage)[rows]
    else:
        ref = np.asarray(plate, dtype=float)
    if ref.shape != printed.shape:
        raise BouncingError(f"plate {ref.shape} and predicted print {printed.shape} differ in shape")
    loss = np.clip(ref - printed, 0.0, None)
    total = float(ref.sum())
    share = float(loss.sum() / total) if total > 0 else 0.0
    row_lost = (loss > tol).any(axis=1)
    r = _runs(row_lost)
    stripes = np.column_stack([s0 + r[:, 0] * ds, s0 + r[:, 1] * ds]) if r.size else np.zeros((0, 2))
    widest = float(((r[:, 1] - r[:, 0]) * ds).max()) if r.size else 0.0
    return StripeStatistics(
        image_area_lost_share=share,
        stripe_count=int(r.shape[0]),
        stripes_s_m=stripes,
        widest_stripe_m=widest,
        lost_length_share=float(row_lost.mean()) if row_lost.size else 0.0,
    )
