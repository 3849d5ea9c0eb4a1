"""Measured FRFs: UFF 58 / 58b (via ``pyuff``) and CSV, and the measurement layout.

A :class:`MeasuredFRF` is one FRF from a reference (excitation) point and
direction to a response point and direction, in SI units, with its kind
(``accelerance``, ``mobility`` or ``receptance``) and any frequency grid
(uneven spacing allowed, strictly increasing). A :class:`MeasurementSet` is the
FRFs of one file plus the file's metadata (``synthetic`` is True for a virtual
experiment; see :mod:`flexmbs.app.virtual_experiment`).

UFF 58 conventions used here
----------------------------
* function type 4 (FRF); ordinate data type 6 (double complex) when written;
  ordinate/denominator "specific data type" 12/13 = acceleration/force
  (accelerance), 11/13 mobility, 8/13 receptance;
* direction codes 1, 2, 3 = +x, +y, +z (4-6 rotations), negative = minus;
* abscissa uneven (spacing 0, the frequencies are stored) or even
  (minimum + increment); ASCII 58 stores the abscissa with 6 significant digits
  (``%13.5e``), so written frequencies round-trip to a relative 5e-6;
* units from the axis unit labels (``m/s^2``, ``g``, ``mm/s^2``, ``m/s``,
  ``mm/s``, ``m``, ``mm``; force ``N`` or ``kN``); labels ``NONE`` are refused
  unless ``assume_si=True`` (nothing defaults silently).

File checks (each a one-line :class:`MeasurementError`)
-------------------------------------------------------
* no dataset 58 in the file ("not dataset 58"); other dataset types (151 header,
  164 units, geometry...) are skipped and listed in ``metadata["skipped_datasets"]``;
* a dataset without its closing ``-1`` line, or with fewer values than it
  declares: "truncated";
* trailing bytes after the last complete dataset: whitespace, NUL and Ctrl-Z
  (DOS end-of-file, a known quirk of some exports) are **tolerated** and counted
  in ``metadata["trailing_bytes_ignored"]``; anything else is **rejected**.

CSV format (one FRF per file)::

    # flexmbs measured FRF
    # kind: accelerance
    # unit: m/(s^2*N)
    # reference: 5 +x
    # response: 5 +x
    # synthetic: false
    freq_hz,real,imag            (or freq_hz,magnitude,phase_deg / phase_rad)

Layout file (TOML): one ``[[point]]`` per measured node and direction::

    [meta]
    name = "seed000_press"
    [[point]]
    node = 5
    direction = "+x"
    roller = "press"
    y_m = 0.0
    sensor = "press_4_x"
"""

from __future__ import annotations

import csv
import difflib
import io
import json
import math
import os
import tempfile
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = [
    "MeasurementError",
    "MeasuredFRF",
    "MeasurementSet",
    "LayoutPoint",
    "Layout",
    "FRF_KINDS",
    "read_uff",
    "write_uff",
    "read_csv",
    "write_csv",
    "read_measurements",
    "read_layout",
    "write_layout",
    "seed_layout",
    "band",
]

FRF_KINDS = ("receptance", "mobility", "accelerance")
SI_UNITS = {"receptance": "m/N", "mobility": "m/(s*N)", "accelerance": "m/(s^2*N)"}
_SPEC_OF_KIND = {"receptance": 8, "mobility": 11, "accelerance": 12}
_KIND_OF_SPEC = {v: k for k, v in _SPEC_OF_KIND.items()}
_NUM_LABEL = {"receptance": "m", "mobility": "m/s", "accelerance": "m/s^2"}
_NUM_SCALE = {
    "accelerance": {"m/s^2": 1.0, "m/s2": 1.0, "m/s**2": 1.0, "mm/s^2": 1e-3, "mm/s2": 1e-3, "g": 9.80665},
    "mobility": {"m/s": 1.0, "mm/s": 1e-3},
    "receptance": {"m": 1.0, "mm": 1e-3, "um": 1e-6},
}
_DEN_SCALE = {"n": 1.0, "kn": 1e3}
_DIRS = {1: "+x", 2: "+y", 3: "+z", 4: "+rx", 5: "+ry", 6: "+rz"}
_DIR_CODE = {v: k for k, v in _DIRS.items()}
_TAIL_OK = b" \t\r\n\x00\x1a"


class MeasurementError(ValueError):
    """A measurement or layout file is invalid (one-line message)."""


def _norm_dir(direction: str | int, where: str) -> str:
    if isinstance(direction, (int, np.integer)):
        code = int(direction)
        if abs(code) not in _DIRS:
            raise MeasurementError(f"{where}: direction code {code} is not a translation/rotation (1..6, sign = sense)")
        d = _DIRS[abs(code)]
        return d if code > 0 else "-" + d[1:]
    text = str(direction).strip().lower()
    if text and text[0] not in "+-":
        text = "+" + text
    if text[1:] not in ("x", "y", "z", "rx", "ry", "rz"):
        raise MeasurementError(f"{where}: direction '{direction}'; allowed: +x, -x, +y, -y, +z, -z (rotations +rx...)")
    return text


def _dir_code(direction: str) -> int:
    code = _DIR_CODE["+" + direction[1:]]
    return code if direction[0] == "+" else -code


@dataclass
class MeasuredFRF:
    """One measured FRF (SI units).

    Attributes
    ----------
    freq_hz
        Strictly increasing frequencies (n,), spacing may be uneven.
    values
        Complex FRF (n,).
    kind
        ``accelerance`` (m/(s^2 N)), ``mobility`` (m/(s N)) or ``receptance`` (m/N).
    reference_node, reference_direction
        Excitation point id and direction (``"+x"``...).
    response_node, response_direction
        Response point id and direction.
    label
        Free text (UFF id line 1).
    """

    freq_hz: np.ndarray
    values: np.ndarray
    kind: str
    reference_node: int
    reference_direction: str
    response_node: int
    response_direction: str
    label: str = ""

    def __post_init__(self) -> None:
        where = f"FRF {self.response_node}{self.response_direction}/{self.reference_node}{self.reference_direction}"
        if self.kind not in FRF_KINDS:
            close = difflib.get_close_matches(str(self.kind), FRF_KINDS, n=1)
            raise MeasurementError(f"{where}: FRF kind '{self.kind}' is not one of {', '.join(FRF_KINDS)}"
                                   + (f"; did you mean '{close[0]}'?" if close else ""))
        self.freq_hz = np.asarray(self.freq_hz, dtype=float).ravel()
        self.values = np.asarray(self.values, dtype=complex).ravel()
        if self.freq_hz.size != self.values.size or self.freq_hz.size < 2:
            raise MeasurementError(f"{where}: {self.freq_hz.size} frequencies and {self.values.size} values; need the same number, >= 2")
        if not (np.all(np.isfinite(self.freq_hz)) and np.all(np.isfinite(self.values))):
            raise MeasurementError(f"{where}: frequencies and values must be finite")
        if np.any(np.diff(self.freq_hz) <= 0) or self.freq_hz[0] < 0:
            raise MeasurementError(f"{where}: frequencies must be >= 0 and strictly increasing")
        self.reference_direction = _norm_dir(self.reference_direction, where)
        self.response_direction = _norm_dir(self.response_direction, where)
        self.reference_node = int(self.reference_node)
        self.response_node = int(self.response_node)

    @property
    def unit(self) -> str:
        return SI_UNITS[self.kind]

    @property
    def is_drive_point(self) -> bool:
        return self.reference_node == self.response_node and self.reference_direction == self.response_direction

    @property
    def key(self) -> tuple[int, str, int, str]:
        return (self.response_node, self.response_direction, self.reference_node, self.reference_direction)

    def converted(self, kind: str) -> "MeasuredFRF":
        """The same FRF as another kind (divide/multiply by i omega; omega = 0 is dropped if needed)."""
        powers = {"receptance": 0, "mobility": 1, "accelerance": 2}
        if kind not in powers:
            raise MeasurementError(f"FRF kind '{kind}' is not one of {', '.join(FRF_KINDS)}")
        p = powers[kind] - powers[self.kind]
        f, v = self.freq_hz, self.values
        if p < 0 and f[0] == 0.0:
            f, v = f[1:], v[1:]
        return replace(self, freq_hz=f.copy(), values=v * (2j * math.pi * f) ** p, kind=kind)


@dataclass
class MeasurementSet:
    """The FRFs of one file and its metadata (``synthetic``, ``description``, truth of a virtual experiment)."""

    frfs: list[MeasuredFRF]
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def synthetic(self) -> bool:
        return bool(self.metadata.get("synthetic", False))

    def find(self, response_node: int, response_direction: str, reference_node: int | None = None,
             reference_direction: str | None = None) -> MeasuredFRF:
        """The FRF with this response (and reference); one-line error listing what is there."""
        rd = _norm_dir(response_direction, self.source)
        for h in self.frfs:
            if h.response_node == int(response_node) and h.response_direction == rd and \
                    (reference_node is None or h.reference_node == int(reference_node)) and \
                    (reference_direction is None or h.reference_direction == _norm_dir(reference_direction, self.source)):
                return h
        have = ", ".join(f"{h.response_node}{h.response_direction}/{h.reference_node}{h.reference_direction}" for h in self.frfs[:8])
        raise MeasurementError(f"{self.source}: no FRF with response {response_node}{rd}; the file has {have}")

    def drive_points(self) -> list[MeasuredFRF]:
        return [h for h in self.frfs if h.is_drive_point]


def band(frf: MeasuredFRF, f_min_hz: float, f_max_hz: float, min_points: int = 5) -> MeasuredFRF:
    """The part of ``frf`` inside ``[f_min_hz, f_max_hz]``; error if (almost) no overlap."""
    if not (0 <= f_min_hz < f_max_hz):
        raise MeasurementError(f"band {f_min_hz:g}-{f_max_hz:g} Hz: need 0 <= f_min < f_max")
    sel = (frf.freq_hz >= f_min_hz) & (frf.freq_hz <= f_max_hz)
    if int(sel.sum()) < min_points:
        raise MeasurementError(
            f"FRF {frf.response_node}{frf.response_direction} covers {frf.freq_hz[0]:g}-{frf.freq_hz[-1]:g} Hz: "
            f"{int(sel.sum())} points in the band {f_min_hz:g}-{f_max_hz:g} Hz (need >= {min_points})")
    return replace(frf, freq_hz=frf.freq_hz[sel], values=frf.values[sel])


# ----------------------------------------------------------------------------
# UFF
# ----------------------------------------------------------------------------


def _scan_uff(data: bytes, where: str) -> tuple[list[tuple[int, str]], int]:
    """Structure check: (offset, type) of each complete dataset, count of tolerated trailing bytes."""
    lines = data.splitlines(keepends=True)
    pos = 0
    i = 0
    blocks: list[tuple[int, str]] = []
    last_end = 0
    while i < len(lines):
        ln = lines[i]
        if ln.strip(_TAIL_OK) == b"":
            pos += len(ln)
            i += 1
            continue
        if ln.strip() != b"-1":
            if blocks:
                bad = data[last_end:].strip(_TAIL_OK)
                raise MeasurementError(f"{where}: {len(bad)} trailing bytes after the last complete dataset "
                                       f"(byte {last_end}: {bad[:20]!r}); remove them or re-export")
            raise MeasurementError(f"{where}: not a universal file (UFF): line {i + 1} is {ln[:30].strip()!r}, expected '    -1'")
        start = pos
        pos += len(ln)
        i += 1
        if i >= len(lines):
            raise MeasurementError(f"{where}: truncated: dataset at byte {start} has no type line")
        tline = lines[i]
        dtype = tline.split()[0].decode("ascii", "replace") if tline.split() else "?"
        if dtype.endswith("b") or dtype.endswith("B"):
            # binary: 1 type line + n ascii lines, then binary data, then the closing -1
            toks = tline.split()
            try:
                n_ascii = int(toks[3])
            except (IndexError, ValueError):
                raise MeasurementError(f"{where}: dataset {dtype} at byte {start}: unreadable binary header") from None
            hdr = b"".join(lines[i:i + 1 + n_ascii])
            body_at = pos + len(hdr)
            close = data.find(b"    -1", body_at)
            while close != -1 and data[close + 6:close + 7] not in (b"\n", b"\r", b""):
                close = data.find(b"    -1", close + 1)
            if close == -1:
                raise MeasurementError(f"{where}: truncated: dataset {dtype} at byte {start} has no closing '-1'")
            end = close + 6
            # continue line scanning after the closing delimiter
            rest = data[end:]
            consumed = len(data) - len(rest)
            lines = data[consumed:].splitlines(keepends=True)
            i, pos = 0, consumed
            blocks.append((start, dtype))
            last_end = consumed
            continue
        closed = False
        while i < len(lines):
            ln = lines[i]
            pos += len(ln)
            i += 1
            if ln.strip() == b"-1" and ln is not tline:
                closed = True
                break
        if not closed:
            raise MeasurementError(f"{where}: truncated: dataset {dtype} at byte {start} has no closing '-1'")
        blocks.append((start, dtype))
        last_end = pos
    tail = len(data) - last_end
    return blocks, tail


def _unit_scale(kind: str, num_label: str, den_label: str, assume_si: bool, where: str) -> float:
    num = (num_label or "").strip()
    den = (den_label or "").strip()
    if num.upper() in ("", "NONE") or den.upper() in ("", "NONE"):
        if assume_si:
            return 1.0
        raise MeasurementError(f"{where}: units not stated (ordinate '{num or 'NONE'}', denominator '{den or 'NONE'}'); "
                               f"if the values are SI ({SI_UNITS[kind]}) pass assume_si=True (--assume-si)")
    table = _NUM_SCALE[kind]
    key = num.replace(" ", "").lower().replace("sec", "s")
    if key not in table:
        raise MeasurementError(f"{where}: ordinate unit '{num}' is not known for {kind}; known: {', '.join(table)}")
    dkey = den.replace(" ", "").lower()
    if dkey not in _DEN_SCALE:
        raise MeasurementError(f"{where}: denominator unit '{den}' is not known; known: N, kN")
    return table[key] / _DEN_SCALE[dkey]


def read_uff(path: str | Path, kind: str | None = None, assume_si: bool = False) -> MeasurementSet:
    """Read the FRFs (dataset 58 / 58b) of a universal file.

    Parameters
    ----------
    path
        The ``.uff`` / ``.unv`` file.
    kind
        FRF kind when the file does not say it (specific data types 0); a file
        that says it must agree.
    assume_si
        Treat ``NONE`` unit labels as SI.

    Raises
    ------
    MeasurementError
        One line: not a UFF file, no dataset 58, truncated, trailing bytes, unknown units.
    """
    import pyuff

    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise MeasurementError(f"{where}: file not found")
    data = path.read_bytes()
    blocks, tail = _scan_uff(data, where)
    types = [t for _, t in blocks]
    if not any(t.lower() in ("58", "58b") for t in types):
        raise MeasurementError(f"{where}: not dataset 58 (FRF): the file holds dataset(s) {', '.join(sorted(set(types))) or 'none'}")
    clean = data.rstrip(_TAIL_OK) + b"\n"
    fd, tmp = tempfile.mkstemp(suffix=".uff")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(clean)
        try:
            uff = pyuff.UFF(tmp)
            sets = uff.read_sets()
        except Exception as err:  # pyuff raises bare Exceptions
            raise MeasurementError(f"{where}: unreadable UFF ({str(err).splitlines()[0][:120] if str(err) else type(err).__name__})") from None
    finally:
        os.unlink(tmp)
    if isinstance(sets, dict):
        sets = [sets]
    frfs: list[MeasuredFRF] = []
    skipped: list[str] = []
    meta: dict[str, Any] = {"synthetic": False}
    for k, s in enumerate(sets):
        typ = int(s.get("type", 0))
        if typ == 151:
            desc = " ".join(str(s.get(f, "")) for f in ("model_name", "description", "db_app", "program"))
            meta["header"] = desc.strip()
            if "SYNTHETIC" in desc.upper():
                meta["synthetic"] = True
            continue
        if typ != 58:
            skipped.append(str(typ))
            continue
        w = f"{where} dataset {k + 1}"
        if int(s.get("func_type", 0)) != 4:
            skipped.append(f"58 (function type {s.get('func_type')}, not an FRF)")
            continue
        x = np.asarray(s.get("x", []), dtype=float)
        v = np.asarray(s.get("data", []))
        n = int(s.get("num_pts", -1))
        if v.size != n or x.size != n:
            raise MeasurementError(f"{w}: truncated: {v.size} of {n} declared values")
        if not np.iscomplexobj(v):
            raise MeasurementError(f"{w}: real-valued ordinate (data type {s.get('ord_data_type')}); an FRF needs complex values")
        spec = int(s.get("ordinate_spec_data_type", 0))
        k_file = _KIND_OF_SPEC.get(spec)
        if k_file is None and spec != 0:
            raise MeasurementError(f"{w}: ordinate specific data type {spec} is not displacement (8), velocity (11) or acceleration (12)")
        if k_file and kind and k_file != kind:
            raise MeasurementError(f"{w}: the file says {k_file}, the caller says {kind}")
        use_kind = k_file or kind
        if use_kind is None:
            raise MeasurementError(f"{w}: FRF type not stated (specific data type 0); pass kind= (--kind)")
        den_spec = int(s.get("orddenom_spec_data_type", 0))
        if den_spec not in (0, 13):
            raise MeasurementError(f"{w}: denominator specific data type {den_spec} is not force (13)")
        scale = _unit_scale(use_kind, s.get("ordinate_axis_units_lab", ""), s.get("orddenom_axis_units_lab", ""), assume_si, w)
        label = str(s.get("id1", "")).strip()
        if label.upper().startswith("SYNTHETIC"):
            meta["synthetic"] = True
        try:
            frfs.append(MeasuredFRF(x, v * scale, use_kind, int(s["ref_node"]), int(s["ref_dir"]),
                                    int(s["rsp_node"]), int(s["rsp_dir"]), label))
        except MeasurementError as err:
            raise MeasurementError(f"{w}: {err}") from None
    if not frfs:
        raise MeasurementError(f"{where}: not dataset 58 FRF data (only {', '.join(skipped)})")
    meta["skipped_datasets"] = skipped
    meta["trailing_bytes_ignored"] = int(tail)
    meta.update(_read_sidecar(path))
    return MeasurementSet(frfs, meta, where)


def _sidecar_path(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def _read_sidecar(path: Path) -> dict[str, Any]:
    side = _sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        return json.loads(side.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise MeasurementError(f"{side}: not valid JSON ({err.msg}, line {err.lineno})") from None


def write_uff(path: str | Path, frfs: Sequence[MeasuredFRF], metadata: dict[str, Any] | None = None,
              binary: bool = False) -> Path:
    """Write FRFs as UFF 58 (ASCII, or 58b with ``binary=True``), atomically.

    A dataset 151 header comes first; ``metadata["synthetic"]`` puts SYNTHETIC
    into the header and into id line 1 of every FRF. Metadata that does not fit
    the 80-character UFF lines (the hidden truth of a virtual experiment) goes
    to the sidecar ``FILE.uff.json``, which :func:`read_uff` merges back.
    """
    import pyuff

    path = Path(path)
    meta = dict(metadata or {})
    synthetic = bool(meta.get("synthetic", False))
    tag = "SYNTHETIC virtual experiment (flexmbs)" if synthetic else "flexmbs"
    desc = str(meta.get("description", ""))[:80]
    sets: list[dict[str, Any]] = [{"type": 151, "model_name": tag[:80], "description": desc or "FRF export",
                                   "db_app": "flexmbs", "program": "flexmbs measurements.write_uff",
                                   "date_db_created": "", "time_db_created": "", "version_db1": 0, "version_db2": 0,
                                   "file_type": 0, "date_db_saved": "", "time_db_saved": "", "date_file_written": "",
                                   "time_file_written": ""}]
    for h in frfs:
        id1 = (("SYNTHETIC " if synthetic else "") + (h.label or f"FRF {h.response_node}{h.response_direction}"))[:80]
        sets.append(pyuff.prepare_58(
            binary=1 if binary else 0, id1=id1, id2=f"kind {h.kind} [{h.unit}]"[:80], id3="flexmbs", id4="NONE", id5="NONE",
            func_type=4, rsp_node=h.response_node, rsp_dir=_dir_code(h.response_direction), ref_node=h.reference_node,
            ref_dir=_dir_code(h.reference_direction), ord_data_type=6, num_pts=h.freq_hz.size, abscissa_spacing=0,
            abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz", ordinate_spec_data_type=_SPEC_OF_KIND[h.kind],
            ordinate_axis_units_lab=_NUM_LABEL[h.kind], orddenom_spec_data_type=13, orddenom_axis_units_lab="N",
            z_axis_spec_data_type=0, data=np.asarray(h.values, dtype=complex), x=np.asarray(h.freq_hz, dtype=float)))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".uff", dir=path.parent)
    os.close(fd)
    os.unlink(tmp)  # pyuff refuses to 'add' to a file that exists but is not UFF
    try:
        pyuff.UFF(tmp).write_sets(sets, mode="add")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    side = {k: v for k, v in meta.items() if k not in ("description",)}
    if side:
        from flexmbs.app.simulate import atomic_write_text

        atomic_write_text(_sidecar_path(path), json.dumps(side, indent=2, default=_json_default))
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


# ----------------------------------------------------------------------------
# CSV
# ----------------------------------------------------------------------------


def write_csv(path: str | Path, frf: MeasuredFRF, form: str = "real_imag", synthetic: bool = False) -> Path:
    """Write one FRF as CSV (``form``: ``real_imag``, ``mag_phase_deg`` or ``mag_phase_rad``), atomically."""
    from flexmbs.app.simulate import atomic_write_text

    forms = {"real_imag": ("real", "imag"), "mag_phase_deg": ("magnitude", "phase_deg"), "mag_phase_rad": ("magnitude", "phase_rad")}
    if form not in forms:
        raise MeasurementError(f"CSV form '{form}'; allowed: {', '.join(forms)}")
    buf = io.StringIO()
    buf.write("# flexmbs measured FRF\n")
    buf.write(f"# kind: {frf.kind}\n# unit: {frf.unit}\n")
    buf.write(f"# reference: {frf.reference_node} {frf.reference_direction}\n# response: {frf.response_node} {frf.response_direction}\n")
    buf.write(f"# synthetic: {'true' if synthetic else 'false'}\n")
    if frf.label:
        buf.write(f"# label: {frf.label}\n")
    a, b = forms[form]
    buf.write(f"freq_hz,{a},{b}\n")
    v = frf.values
    if form == "real_imag":
        c1, c2 = v.real, v.imag
    else:
        c1 = np.abs(v)
        c2 = np.degrees(np.angle(v)) if form == "mag_phase_deg" else np.angle(v)
    for f, x, y in zip(frf.freq_hz, c1, c2):
        buf.write(f"{f:.17g},{x:.17g},{y:.17g}\n")
    atomic_write_text(Path(path), buf.getvalue())
    return Path(path)


def read_csv(path: str | Path) -> MeasurementSet:
    """Read one FRF written by :func:`write_csv` (or by hand in that format)."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise MeasurementError(f"{where}: file not found")
    text = path.read_text(encoding="utf-8", errors="replace")
    meta: dict[str, str] = {}
    body: list[str] = []
    for ln in text.splitlines():
        s = ln.strip()
        if not s:
            continue
        if s.startswith("#"):
            k, sep, v = s[1:].partition(":")
            if sep:
                meta[k.strip().lower()] = v.strip()
            continue
        body.append(s)
    for need in ("kind", "reference", "response"):
        if need not in meta:
            raise MeasurementError(f"{where}: header line '# {need}: ...' missing (see flexmbs.app.measurements)")
    kind = meta["kind"]
    if kind not in FRF_KINDS:
        raise MeasurementError(f"{where}: kind '{kind}' is not one of {', '.join(FRF_KINDS)}")
    if "unit" in meta and meta["unit"] != SI_UNITS[kind]:
        raise MeasurementError(f"{where}: unit '{meta['unit']}'; a CSV {kind} must be in {SI_UNITS[kind]}")
    try:
        (rn, rd), (sn, sd) = (meta["reference"].split(), meta["response"].split())
        rn_i, sn_i = int(rn), int(sn)
    except ValueError:
        raise MeasurementError(f"{where}: '# reference:'/'# response:' must be 'NODE DIRECTION', e.g. '5 +x'") from None
    if not body:
        raise MeasurementError(f"{where}: no column header and data")
    rows = list(csv.reader(body))
    cols = [c.strip().lower() for c in rows[0]]
    forms = {("freq_hz", "real", "imag"), ("freq_hz", "magnitude", "phase_deg"), ("freq_hz", "magnitude", "phase_rad")}
    if tuple(cols) not in forms:
        raise MeasurementError(f"{where}: columns {','.join(cols)}; allowed: freq_hz,real,imag | freq_hz,magnitude,phase_deg | freq_hz,magnitude,phase_rad")
    try:
        arr = np.array([[float(x) for x in r] for r in rows[1:]], dtype=float)
    except ValueError as err:
        raise MeasurementError(f"{where}: non-numeric value ({err})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MeasurementError(f"{where}: every data row needs 3 values")
    f, a, b = arr.T
    if cols[1] == "real":
        v = a + 1j * b
    else:
        ph = np.radians(b) if cols[2] == "phase_deg" else b
        v = a * np.exp(1j * ph)
    try:
        h = MeasuredFRF(f, v, kind, rn_i, rd, sn_i, sd, meta.get("label", ""))
    except MeasurementError as err:
        raise MeasurementError(f"{where}: {err}") from None
    return MeasurementSet([h], {"synthetic": meta.get("synthetic", "false").lower() == "true"}, where)


def read_measurements(path: str | Path, **kw: Any) -> MeasurementSet:
    """Read a ``.uff``/``.unv`` (UFF 58) or ``.csv`` measurement by its extension."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return read_csv(p)
    if p.suffix.lower() in (".uff", ".unv", ".uf"):
        return read_uff(p, **kw)
    raise MeasurementError(f"{p}: unknown measurement format '{p.suffix}'; allowed: .uff, .unv, .csv")


# ----------------------------------------------------------------------------
# layout
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class LayoutPoint:
    """A measured node and direction on the rig, and the model sensor it corresponds to."""

    node: int
    direction: str
    roller: str
    y_m: float
    sensor: str


@dataclass
class Layout:
    """Measurement layout: (node, direction) -> :class:`LayoutPoint`."""

    points: list[LayoutPoint]
    name: str = "layout"

    def point(self, node: int, direction: str) -> LayoutPoint:
        d = _norm_dir(direction, self.name)
        for p in self.points:
            if p.node == int(node) and p.direction[1:] == d[1:]:
                return p
        raise MeasurementError(f"layout '{self.name}': node {node} direction {d} is not in the layout")

    def sign(self, node: int, direction: str) -> float:
        """+1 if the measured direction has the sense of the layout point's, else -1."""
        d = _norm_dir(direction, self.name)
        return 1.0 if self.point(node, d).direction[0] == d[0] else -1.0


def seed_layout(sensor_y_m: Sequence[float], rollers: Iterable[str] = ("press", "anilox"),
                directions: Iterable[str] = ("x", "z")) -> Layout:
    """Seed 000's layout: triaxial accelerometers at the model's sensor positions along each roller.

    Node ids: press 1..9, anilox 101..109 (centre = 5 / 105); directions +x, +z.
    """
    pts = []
    for r_i, r in enumerate(rollers):
        base = 1 + 100 * (0 if r == "press" else 1) if r in ("press", "anilox") else 1 + 100 * r_i
        for i, y in enumerate(sensor_y_m):
            for d in directions:
                pts.append(LayoutPoint(base + i, "+" + d, r, float(y), f"{r}_{i}_{d}"))
    return Layout(pts, "seed000")


def read_layout(path: str | Path) -> Layout:
    """Read a layout TOML (module docstring); one-line errors."""
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: layout file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise MeasurementError(f"{path}: not valid TOML ({err})") from None
    pts = []
    seen = set()
    for k, p in enumerate(data.get("point", [])):
        missing = [f for f in ("node", "direction", "roller", "y_m", "sensor") if f not in p]
        if missing:
            raise MeasurementError(f"{path}: point {k + 1} lacks {', '.join(missing)}")
        extra = set(p) - {"node", "direction", "roller", "y_m", "sensor"}
        if extra:
            raise MeasurementError(f"{path}: point {k + 1} has unknown field(s) {sorted(extra)}")
        if p["roller"] not in ("press", "anilox"):
            raise MeasurementError(f"{path}: point {k + 1}: roller '{p['roller']}'; allowed: press, anilox")
        d = _norm_dir(p["direction"], f"{path} point {k + 1}")
        if (int(p["node"]), d[1:]) in seen:
            raise MeasurementError(f"{path}: node {p['node']} direction {d[1:]} appears twice")
        seen.add((int(p["node"]), d[1:]))
        pts.append(LayoutPoint(int(p["node"]), d, str(p["roller"]), float(p["y_m"]), str(p["sensor"])))
    if not pts:
        raise MeasurementError(f"{path}: no [[point]] entries")
    return Layout(pts, str(data.get("meta", {}).get("name", path.stem)))


def write_layout(path: str | Path, layout: Layout) -> Path:
    """Write a layout TOML, atomically."""
    from flexmbs.app.simulate import atomic_write_text

    out = [f'[meta]\nname = "{layout.name}"\n']
    for p in layout.points:
        out.append(f'[[point]]\nnode = {p.node}\ndirection = "{p.direction}"\nroller = "{p.roller}"\n'
                   f'y_m = {p.y_m!r}\nsensor = "{p.sensor}"\n')
    atomic_write_text(Path(path), "\n".join(out))
    return Path(path)
