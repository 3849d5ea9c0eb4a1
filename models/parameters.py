"""Parameter sets: values with units and sources, loaded strictly from TOML.

A parameter set file is TOML with a ``[meta]`` table and one inline table per
parameter::

    [meta]
    name = "arm_ti6al4v"
    description = "..."

    [params]
    density_kg_per_m3 = { value = 4430.0, unit = "kg/m^3", source = "seed 001, Table 1", check = "positive" }

Every parameter has ``value`` (a float or a list of floats), ``unit`` and
``source``. ``check`` (schema files only) is one of ``positive``,
``nonnegative``, ``fraction`` (0 <= v <= 1), ``open_fraction`` (0 < v < 1),
``poisson`` (-1 < v < 0.5) or ``any``.

The packaged file of a set is its *schema*: a user file is checked against it.
A user file names the schema it follows with ``meta.base``; every key must be
a key of the schema with the same unit. Keys a user file omits are taken from
the schema only when ``meta.base`` is given (so nothing defaults silently);
``flexmbs params`` lists every key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Iterable, Mapping

__all__ = [
    "Param",
    "ParameterSet",
    "ParameterError",
    "load_parameter_set",
    "packaged_sets",
    "parse_overrides",
]

CHECKS = ("positive", "nonnegative", "fraction", "open_fraction", "poisson", "any")


class ParameterError(ValueError):
    """A parameter file or override is invalid; the message is one line."""


@dataclass(frozen=True)
class Param:
    """One parameter value with its unit and source.

    Parameters
    ----------
    value
        A float or a tuple of floats (SI units).
    unit
        Unit string, e.g. ``"kg/m^3"``; ``"1"`` for dimensionless.
    source
        Where the value comes from, e.g. ``"seed 001, Table 1"``.
    check
        The allowed range (see module docstring).
    """

    value: float | tuple[float, ...]
    unit: str
    source: str
    check: str = "any"


@dataclass
class ParameterSet:
    """A named, validated mapping of parameter names to :class:`Param`.

    Access values with ``pset["density_kg_per_m3"]`` (returns the float) or the
    full record with ``pset.param(name)``. Unknown names raise
    :class:`ParameterError` naming the closest valid names.
    """

    name: str
    params: dict[str, Param]
    origin: str = "<memory>"
    description: str = ""
    overrides: dict[str, float | tuple[float, ...]] = field(default_factory=dict)

    def _unknown(self, key: str) -> ParameterError:
        close = difflib.get_close_matches(key, list(self.params), n=3, cutoff=0.5)
        hint = f"; closest valid names: {', '.join(close)}" if close else ""
        return ParameterError(f"{self.origin}: unknown parameter '{key}'{hint}")

    def param(self, key: str) -> Param:
        """Return the :class:`Param` record of ``key``."""
        if key not in self.params:
            raise self._unknown(key)
        return self.params[key]

    def __getitem__(self, key: str) -> float | tuple[float, ...]:
        return self.param(key).value

    def __contains__(self, key: object) -> bool:
        return key in self.params

    def keys(self) -> Iterable[str]:
        return self.params.keys()

    def with_values(self, source: str = "override", **values: float | Iterable[float]) -> "ParameterSet":
        """Return a copy with some values replaced (checked like a file).

        Parameters
        ----------
        source
            Source text recorded for the replaced values.
        **values
            Parameter names and their new values.
        """
        new = dict(self.params)
        changed = dict(self.overrides)
        for key, val in values.items():
            old = self.param(key)
            v = _coerce_value(val, self.origin, key, old.value)
            _check_value(v, old.check, self.origin, key)
            new[key] = Param(v, old.unit, source, old.check)
            changed[key] = v
        return ParameterSet(self.name, new, self.origin, self.description, changed)

    def to_dict(self) -> dict[str, dict[str, object]]:
        """Plain-data form for provenance (JSON-serialisable)."""
        out: dict[str, dict[str, object]] = {}
        for k, p in self.params.items():
            v = list(p.value) if isinstance(p.value, tuple) else p.value
            out[k] = {"value": v, "unit": p.unit, "source": p.source}
        return out


def _coerce_value(val: object, origin: str, key: str, like: object) -> float | tuple[float, ...]:
    want_list = isinstance(like, tuple)
    if isinstance(val, bool):
        raise ParameterError(f"{origin}: parameter '{key}' must be a number, got a boolean")
    if want_list:
        if isinstance(val, (int, float)):
            val = [val]
        if not isinstance(val, (list, tuple)) or not val:
            raise ParameterError(f"{origin}: parameter '{key}' must be a non-empty list of numbers")
        try:
            return tuple(float(x) for x in val)
        except (TypeError, ValueError):
            raise ParameterError(f"{origin}: parameter '{key}' must be a list of numbers, got {val!r}") from None
    if isinstance(val, (list, tuple)):
        raise ParameterError(f"{origin}: parameter '{key}' must be a single number, got a list")
    try:
        return float(val)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{origin}: parameter '{key}' must be a number, got {val!r}") from None


def _check_value(value: float | tuple[float, ...], check: str, origin: str, key: str) -> None:
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if math.isnan(v) or math.isinf(v):
            raise ParameterError(f"{origin}: parameter '{key}' is {v}; a finite number is required")
        bad = {
            "positive": v <= 0,
            "nonnegative": v < 0,
            "fraction": not (0 <= v <= 1),
            "open_fraction": not (0 < v < 1),
            "poisson": not (-1 < v < 0.5),
            "any": False,
        }[check]
        if bad:
            allowed = {
                "positive": "> 0",
                "nonnegative": ">= 0",
                "fraction": "in [0, 1]",
                "open_fraction": "in (0, 1)",
                "poisson": "in (-1, 0.5) for an isotropic material",
            }[check]
            raise ParameterError(f"{origin}: parameter '{key}' = {v:g} is not allowed; it must be {allowed}")


def _read_toml(path: Path | str, text: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError(f"{path}: not valid TOML ({err})") from None


def _parse_entries(data: dict, origin: str, schema: ParameterSet | None) -> dict[str, Param]:
    allowed_top = {"meta", "params"}
    for top in data:
        if top not in allowed_top:
            raise ParameterError(f"{origin}: unknown table '[{top}]'; allowed: [meta], [params]")
    entries = data.get("params")
    if not isinstance(entries, dict) or not entries:
        raise ParameterError(f"{origin}: no [params] table with parameters")
    out: dict[str, Param] = {}
    for key, entry in entries.items():
        if schema is not None and key not in schema.params:
            close = difflib.get_close_matches(key, list(schema.params), n=3, cutoff=0.5)
            hint = f"; closest valid names: {', '.join(close)}" if close else ""
            raise ParameterError(f"{origin}: unknown parameter '{key}'{hint}")
        if not isinstance(entry, dict):
            raise ParameterError(
                f"{origin}: parameter '{key}' must be a table {{ value = ..., unit = \"...\", source = \"...\" }}"
            )
        extra = set(entry) - {"value", "unit", "source", "check"}
        if extra:
            raise ParameterError(f"{origin}: parameter '{key}' has unknown field(s) {sorted(extra)}; allowed: value, unit, source")
        for need in ("value", "unit", "source"):
            if need not in entry:
                raise ParameterError(f"{origin}: parameter '{key}' has no {need}")
        unit = entry["unit"]
        if not isinstance(unit, str) or not unit.strip():
            raise ParameterError(f"{origin}: parameter '{key}' has an empty unit (use \"1\" for dimensionless)")
        source = entry["source"]
        if not isinstance(source, str) or not source.strip():
            raise ParameterError(f"{origin}: parameter '{key}' has an empty source")
        if schema is not None:
            ref = schema.params[key]
            if unit != ref.unit:
                raise ParameterError(f"{origin}: parameter '{key}' has unit '{unit}'; expected '{ref.unit}'")
            check = ref.check
            like = ref.value
        else:
            check = entry.get("check", "any")
            if check not in CHECKS:
                raise ParameterError(f"{origin}: parameter '{key}' has check '{check}'; allowed: {', '.join(CHECKS)}")
            like = tuple(entry["value"]) if isinstance(entry["value"], list) else 0.0
        value = _coerce_value(entry["value"], origin, key, like)
        _check_value(value, check, origin, key)
        out[key] = Param(value, unit, source, check)
    return out


def packaged_sets() -> list[str]:
    """Names of the parameter sets shipped with flexmbs."""
    folder = resources.files("flexmbs.models") / "parameter_sets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _load_packaged(name: str) -> ParameterSet:
    folder = resources.files("flexmbs.models") / "parameter_sets"
    res = folder / f"{name}.toml"
    if not res.is_file():
        close = difflib.get_close_matches(name, packaged_sets(), n=3, cutoff=0.4)
        hint = f"; closest: {', '.join(close)}" if close else f"; available: {', '.join(packaged_sets())}"
        raise ParameterError(f"unknown parameter set '{name}'{hint}")
    origin = f"parameter_sets/{name}.toml"
    data = _read_toml(origin, res.read_text(encoding="utf-8"))
    meta = data.get("meta", {})
    params = _parse_entries(data, origin, None)
    return ParameterSet(meta.get("name", name), params, origin, meta.get("description", ""))


def parse_overrides(items: Iterable[str]) -> dict[str, str]:
    """Parse ``KEY=VALUE`` strings (``--set``) into a dict of raw strings."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(f"--set '{item}': expected KEY=VALUE")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise ParameterError(f"--set '{item}': empty key")
        out[k] = v.strip()
    return out


def _parse_override_value(raw: str, key: str) -> float | list[float]:
    text = raw.strip()
    try:
        if text.startswith("["):
            parsed = tomllib.loads(f"v = {text}")["v"]
            return [float(x) for x in parsed]
        if "," in text:
            return [float(x) for x in text.split(",")]
        return float(text)
    except (ValueError, TypeError, tomllib.TOMLDecodeError):
        raise ParameterError(f"--set {key}={raw}: value is not a number or a list of numbers") from None


def load_parameter_set(
    name_or_path: str | Path,
    overrides: Mapping[str, object] | None = None,
    schema: str | None = None,
) -> ParameterSet:
    """Load a parameter set, strictly.

    Parameters
    ----------
    name_or_path
        A packaged set name (e.g. ``"arm_ti6al4v"``) or a path to a TOML file.
    overrides
        ``{key: value}``; string values are parsed as numbers (``--set``).
    schema
        Packaged set a user file is checked against; default: the file's
        ``meta.base``. A user file without a base and without ``schema`` must
        be complete and is checked against nothing but itself.

    Returns
    -------
    ParameterSet

    Raises
    ------
    ParameterError
        With a one-line message naming file and key.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        origin = str(path)
        if not path.is_file():
            raise ParameterError(f"{origin}: parameter file not found")
        data = _read_toml(origin, path.read_text(encoding="utf-8"))
        meta = data.get("meta", {})
        if not isinstance(meta, dict):
            raise ParameterError(f"{origin}: [meta] must be a table")
        unknown_meta = set(meta) - {"name", "description", "base"}
        if unknown_meta:
            raise ParameterError(f"{origin}: unknown [meta] field(s) {sorted(unknown_meta)}; allowed: name, description, base")
        base_name = schema or meta.get("base")
        base = _load_packaged(base_name) if base_name else None
        params = _parse_entries(data, origin, base)
        if base is not None:
            missing = [k for k in base.params if k not in params]
            if missing and not meta.get("base"):
                raise ParameterError(
                    f"{origin}: missing parameter(s) {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}; "
                    f"add them or set meta.base = \"{base_name}\" to take the rest from it"
                )
            merged = dict(base.params)
            merged.update(params)
            params = merged
        pset = ParameterSet(meta.get("name", path.stem), params, origin, meta.get("description", ""))
    else:
        pset = _load_packaged(str(name_or_path))
    if overrides:
        values: dict[str, object] = {}
        for key, raw in overrides.items():
            pset.param(key)  # unknown key -> closest names
            values[key] = _parse_override_value(raw, key) if isinstance(raw, str) else raw
        try:
            pset = pset.with_values(source="override (--set)", **values)  # type: ignore[arg-type]
        except ParameterError as err:
            raise ParameterError(str(err).replace(pset.origin + ":", f"{pset.origin} (--set):", 1)) from None
    return pset
