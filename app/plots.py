"""Plots: each takes computed data, an optional ``ax``, and returns the figure.

Plotting never computes (DESIGN.md convention 1-2): the spectra, metrics and
sweeps come in finished. matplotlib is imported only when a function is
called; figures are ``matplotlib.figure.Figure`` objects (no pyplot state, no
``show()``), written by :func:`save_figure` as PNG and PDF.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = [
    "save_figure",
    "plot_joint_angles",
    "plot_tip_displacement",
    "plot_spectrum",
    "plot_parameter_sweep",
]


def _axes(ax=None, nrows: int = 1, ncols: int = 1, figsize=(7.0, 4.0)):
    from matplotlib.figure import Figure

    if ax is not None:
        axes = ax if isinstance(ax, (list, tuple, np.ndarray)) else [ax]
        return axes[0].figure, list(np.ravel(axes))
    fig = Figure(figsize=figsize, layout="constrained")
    axs = fig.subplots(nrows, ncols, squeeze=False)
    return fig, list(axs.ravel())


def save_figure(fig: Any, out_dir: str | Path, name: str, dpi: int = 130) -> list[Path]:
    """Write ``name``.png and ``name``.pdf into ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        tmp = out / f".{name}.tmp.{ext}"
        fig.savefig(tmp, dpi=dpi, format=ext)
        final = out / f"{name}.{ext}"
        tmp.replace(final)
        paths.append(final)
    return paths


def plot_joint_angles(results: dict[str, Any], t_off_s: float | None = None, ax=None, difference: bool = True):
    """Joint angles of several results (seed 001 Figure 3), and their difference.

    Parameters
    ----------
    results
        ``{label: Result}`` with ``time_s`` and ``joint_angles_rad`` signals; the first is the reference.
    t_off_s
        Torque cut-off, drawn as a vertical line.
    ax
        Two (three with ``difference``) axes, or None.
    difference
        Add a panel with each result minus the first, in millidegrees (same time grid required).
    """
    fig, axs = _axes(ax, 3 if difference else 2, 1, figsize=(7.5, 7.5 if difference else 5.5))
    styles = ["-", "--", ":", "-."]
    for j, a in enumerate(axs[:2]):
        for k, (label, res) in enumerate(results.items()):
            a.plot(res.signals["time_s"], np.degrees(res.signals["joint_angles_rad"][:, j]), styles[k % 4], lw=1.2, label=label)
        if t_off_s is not None:
            a.axvline(t_off_s, color="0.5", lw=0.8, ls=":")
        a.set_ylabel(f"theta{j + 1} [deg]")
        a.grid(alpha=0.3)
    if difference and len(axs) > 2:
        items = list(results.items())
        ref_label, ref = items[0]
        a = axs[2]
        for label, res in items[1:]:
            if len(res.signals["time_s"]) != len(ref.signals["time_s"]):
                continue
            diff = np.degrees(res.signals["joint_angles_rad"] - ref.signals["joint_angles_rad"]) * 1e3
            a.plot(res.signals["time_s"], diff[:, 0], lw=1.0, label=f"theta1: {label} - {ref_label}")
            a.plot(res.signals["time_s"], diff[:, 1], lw=1.0, label=f"theta2: {label} - {ref_label}")
        a.set_ylabel("difference [mdeg]")
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=7)
    axs[0].legend(loc="best", fontsize=8)
    axs[-1].set_xlabel("time [s]")
    axs[0].set_title("Joint angles, rigid vs flexible")
    return fig


def plot_tip_displacement(time_s: np.ndarray, u_m: np.ndarray, window_s: tuple[float, float] | None = None,
                          t_off_s: float | None = None, ax=None, label: str = "|u| = |x_f - x_r|"):
    """Elastic tip displacement magnitude over time (with the metric window shaded)."""
    fig, axs = _axes(ax)
    a = axs[0]
    mag = np.linalg.norm(np.atleast_2d(u_m.T).T, axis=1) if np.ndim(u_m) > 1 else np.abs(u_m)
    a.plot(time_s, mag * 1e3, lw=0.9, label=label)
    if window_s:
        a.axvspan(*window_s, color="tab:orange", alpha=0.15, label="metric window")
    if t_off_s is not None:
        a.axvline(t_off_s, color="0.5", lw=0.8, ls=":", label="t_off")
    a.set_xlabel("time [s]")
    a.set_ylabel("tip displacement [mm]")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    return fig


def plot_spectrum(spectra: dict[str, tuple[np.ndarray, np.ndarray]], peaks_hz: dict[str, Sequence[float]] | None = None,
                  ax=None, f_max_hz: float | None = None, logy: bool = True):
    """Amplitude spectra (seed 001 Table 2), peaks marked.

    Parameters
    ----------
    spectra
        ``{label: (freq_hz, amplitude_m)}``.
    peaks_hz
        ``{label: [f, ...]}`` to mark.
    """
    fig, axs = _axes(ax)
    a = axs[0]
    for label, (f, amp) in spectra.items():
        line = a.semilogy(f, amp * 1e3, lw=1.0, label=label)[0] if logy else a.plot(f, amp * 1e3, lw=1.0, label=label)[0]
        for fp in (peaks_hz or {}).get(label, []):
            i = int(np.argmin(np.abs(f - fp)))
            a.plot([f[i]], [amp[i] * 1e3], "o", color=line.get_color(), ms=4)
            a.annotate(f"{fp:.1f}", (f[i], amp[i] * 1e3), textcoords="offset points", xytext=(3, 4), fontsize=7)
    if f_max_hz:
        a.set_xlim(0, f_max_hz)
    a.set_xlabel("frequency [Hz]")
    a.set_ylabel("amplitude [mm]")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    return fig


def plot_parameter_sweep(x: np.ndarray, ys: dict[str, np.ndarray], xlabel: str, ylabel: str, ax=None,
                         title: str = "", mark_x: float | None = None):
    """One quantity (or several) over a swept parameter (seed 001 Figure 4)."""
    fig, axs = _axes(ax)
    a = axs[0]
    for label, y in ys.items():
        a.plot(x, y, "o-", ms=4, label=label)
    if mark_x is not None:
        a.axvline(mark_x, color="0.5", lw=0.8, ls=":")
    a.set_xlabel(xlabel)
    a.set_ylabel(ylabel)
    if title:
        a.set_title(title)
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    return fig


# ----------------------------------------------------------------------------
# printing colour unit: plate image, predicted print, bounce map
# ----------------------------------------------------------------------------


def plot_plate_and_print(plate_coverage: np.ndarray, print_coverage: np.ndarray, repeat_m: float, width_m: float,
                         ds_m: float, s_start_m: float = 0.0, lost_mask: np.ndarray | None = None,
                         stripes_s_m: np.ndarray | None = None, ax=None, title: str = ""):
    """The plate image (one repeat) beside the predicted print strip.

    Both are drawn with the web direction ``s`` horizontal and the print width
    ``y`` vertical, ink dark (coverage 1 = black, 0 = white). The strip is shown
    whole (``v * T`` long) with the repeat boundaries dotted; image area that did
    not print (``lost_mask``) is overlaid in red, and ``stripes_s_m`` (rows of
    ``[s_start, s_end)``) are marked along the top edge so that stripes narrower
    than a screen pixel stay visible.

    Parameters
    ----------
    plate_coverage
        (n_rows, n_cols) plate coverage, rows along ``s`` over one repeat.
    print_coverage
        (n_strip, n_cols) printed coverage of the strip, row pitch ``ds_m``, first row at ``s_start_m``.
    ax
        Two axes, or None.
    """
    from matplotlib.colors import ListedColormap

    plate = np.asarray(plate_coverage, dtype=float)
    printed = np.asarray(print_coverage, dtype=float)
    length_m = printed.shape[0] * ds_m
    if ax is None:
        from matplotlib.figure import Figure

        ratio = max(length_m, 1e-9) / repeat_m
        fig = Figure(figsize=(min(4.0 + 2.5 * ratio, 16.0), 3.6), layout="constrained")
        axs = list(fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, min(max(ratio, 1.0), 6.0)]}))
    else:
        fig, axs = _axes(ax)
    a0, a1 = axs[0], axs[1]
    y0, y1 = -0.5 * width_m, 0.5 * width_m
    a0.imshow(plate.T, cmap="Greys", vmin=0.0, vmax=1.0, origin="lower", aspect="auto",
              extent=(0.0, repeat_m, y0, y1), interpolation="antialiased")
    a0.set_title("plate (one repeat)")
    a0.set_xlabel("s along the repeat [m]")
    a0.set_ylabel("y across the print width [m]")
    s0 = s_start_m
    a1.imshow(printed.T, cmap="Greys", vmin=0.0, vmax=1.0, origin="lower", aspect="auto",
              extent=(s0, s0 + length_m, y0, y1), interpolation="antialiased")
    if lost_mask is not None and np.any(lost_mask):
        over = np.ma.masked_where(~np.asarray(lost_mask, dtype=bool).T, np.ones(printed.T.shape))
        a1.imshow(over, cmap=ListedColormap(["tab:red"]), vmin=0, vmax=1, alpha=0.6, origin="lower",
                  aspect="auto", extent=(s0, s0 + length_m, y0, y1), interpolation="nearest")
    k_first = int(np.ceil(s0 / repeat_m))
    for k in range(k_first, int(np.floor((s0 + length_m) / repeat_m)) + 1):
        a1.axvline(k * repeat_m, color="tab:blue", lw=0.6, ls=":")
    if stripes_s_m is not None:
        for sa, sb in np.asarray(stripes_s_m, dtype=float).reshape(-1, 2):
            a1.axvspan(sa, max(sb, sa + 0.002 * length_m), ymin=0.97, ymax=1.0, color="tab:red", lw=0)
    a1.set_title(title or "predicted print (white: contact lost)")
    a1.set_xlabel("s along the web [m] (dotted: repeats)")
    return fig


def plot_bounce_map(time_s: np.ndarray, in_contact: np.ndarray, y_centres_m: np.ndarray,
                    width_shares_m: np.ndarray, ax=None, title: str = ""):
    """Contact (white) and contact loss (red) of every nip spring over time."""
    from matplotlib.colors import ListedColormap

    fig, axs = _axes(ax, figsize=(7.0, 3.2))
    a = axs[0]
    t = np.asarray(time_s, dtype=float)
    lost = ~np.asarray(in_contact, dtype=bool)
    y = np.asarray(y_centres_m, dtype=float)
    dy = np.asarray(width_shares_m, dtype=float)
    t_edges = np.append(t, t[-1] + (t[-1] - t[-2]))
    y_edges = np.append(y - 0.5 * dy, y[-1] + 0.5 * dy[-1])
    a.pcolormesh(t_edges, y_edges, lost.T.astype(float), cmap=ListedColormap(["white", "tab:red"]),
                 vmin=0, vmax=1, shading="flat")
    a.set_xlabel("time [s]")
    a.set_ylabel("spring centre y [m]")
    a.set_title(title or "contact loss per nip spring (red)")
    return fig


__all__ += ["plot_plate_and_print", "plot_bounce_map"]


def plot_convergence_loglog(n_values: np.ndarray, errors_pct: dict[str, np.ndarray], ax=None,
                            reference_slope: float | None = 2.0, xlabel: str = "body segments N",
                            ylabel: str = "|error| [%]", title: str = ""):
    """|relative error| vs discretisation size on log-log axes, with a reference slope.

    Parameters
    ----------
    n_values
        Discretisation counts (x axis).
    errors_pct
        ``{label: error in percent per n}``; signs are dropped, zeros skipped.
        Labels containing ``"f2"`` are drawn dashed.
    reference_slope
        Draw ``|e| ~ N^-slope`` through the first curve's last point (None: no line).
    """
    fig, axs = _axes(ax, figsize=(8.0, 5.5))
    a = axs[0]
    n = np.asarray(n_values, dtype=float)
    markers = ["o", "s", "^", "v", "D", "x", "+", "*"]
    first = None
    for k, (label, e) in enumerate(errors_pct.items()):
        mag = np.abs(np.asarray(e, dtype=float))
        ok = mag > 0
        ls = "--" if "f2" in label else "-"
        a.loglog(n[ok], mag[ok], ls, marker=markers[(k // 2) % len(markers)], color=f"C{(k // 2) % 10}", ms=4, lw=1.1,
                 label=label)
        if first is None and ok.any():
            first = (n[ok][-1], mag[ok][-1])
    if reference_slope and first is not None:
        x = np.array([n.min(), n.max()])
        a.loglog(x, first[1] * (x / first[0]) ** (-reference_slope), ":", color="0.4", lw=1.0,
                 label=f"slope -{reference_slope:g}")
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    a.xaxis.set_major_locator(FixedLocator(n))
    a.xaxis.set_major_formatter(lambda v, _pos: f"{v:g}")
    a.xaxis.set_minor_locator(NullLocator())
    a.xaxis.set_minor_formatter(NullFormatter())
    a.set_xlabel(xlabel)
    a.set_ylabel(ylabel)
    if title:
        a.set_title(title)
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=7, ncol=2, loc="lower left")
    return fig


def plot_roller_mode_shapes(y_m: np.ndarray, deflection: np.ndarray, pieces: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
                            marks: dict[str, Sequence[float]] | None = None, mode_labels: Sequence[str] | None = None,
                            ax=None, title: str = ""):
    """Bending mode shapes along a roller axis: continuous lines plus piecewise-straight (rigid-body) shapes.

    Parameters
    ----------
    y_m, deflection
        Reference shapes: node positions ``(n,)`` and deflections ``(n, n_modes)`` (one panel per mode).
    pieces
        ``{label: (bounds (n_bodies, 2), values (n_bodies, 2, n_modes))}``: each body drawn as a straight piece.
    marks
        ``{label: [y, ...]}`` drawn as vertical lines (shoulders, bearings).
    mode_labels
        Panel titles.
    """
    w = np.atleast_2d(np.asarray(deflection, dtype=float).T).T
    n_modes = w.shape[1]
    fig, axs = _axes(ax, n_modes, 1, figsize=(7.5, 2.6 * n_modes + 0.6))
    styles = ["o-", "s--", "^-."]
    for j, a in enumerate(axs[:n_modes]):
        a.plot(y_m, w[:, j], "-", color="k", lw=1.4, label="Timoshenko FE")
        for k, (label, (bounds, vals)) in enumerate((pieces or {}).items()):
            b = np.asarray(bounds, dtype=float)
            v = np.asarray(vals, dtype=float)
            color = f"C{k}"
            for i in range(b.shape[0]):
                a.plot(b[i], v[i, :, j], styles[k % len(styles)], color=color, ms=3, lw=1.2,
                       label=label if i == 0 else None)
        for k, (label, ys) in enumerate((marks or {}).items()):
            for i, y in enumerate(ys):
                a.axvline(y, color="0.5", lw=0.8, ls=[":", "-."][k % 2], label=label if i == 0 else None)
        a.axhline(0.0, color="0.8", lw=0.6)
        a.set_ylabel("deflection [-]")
        if mode_labels is not None and j < len(mode_labels):
            a.set_title(mode_labels[j], fontsize=9)
        a.grid(alpha=0.3)
    axs[0].legend(fontsize=7, loc="best")
    axs[n_modes - 1].set_xlabel("axial position y [m]")
    if title:
        fig.suptitle(title)
    return fig


__all__ += ["plot_convergence_loglog", "plot_roller_mode_shapes"]


def plot_frf_overlay(freq_hz: np.ndarray, curves: dict[str, np.ndarray], ax=None, title: str = "",
                     unit: str = "m/(s^2*N)"):
    """Magnitude (log) and phase of complex FRFs on one frequency axis (e.g. measured vs fitted).

    ``ax``: None, or a pair of axes (magnitude, phase). Returns the figure.
    """
    fig, axes = _axes(ax, nrows=2, figsize=(7.0, 5.0))
    am, ap = axes[0], axes[1]
    for i, (label, h) in enumerate(curves.items()):
        style = {"lw": 1.0} if i == 0 else {"lw": 1.4, "ls": "--"}
        am.semilogy(freq_hz, np.abs(h), label=label, **style)
        ap.plot(freq_hz, (np.degrees(np.angle(h)) + 90.0) % 360.0 - 90.0, label=label, **style)
    am.set_ylabel(f"|H| [{unit}]")
    ap.set_ylabel("phase [deg, -90..270]")
    ap.set_xlabel("frequency [Hz]")
    am.legend(loc="best", fontsize=8)
    if title:
        am.set_title(title)
    return fig
