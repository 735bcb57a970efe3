"""Measured responses as users have them: a CSV (or a ``vtcd run`` netCDF) along the line.

CSV layout: a position column ``x`` (m, car-body centre, x = 0 where recording starts) or a
``time`` column (s, converted with the configuration's speed), then one column per channel named
``{variable}_w{wheelset}_{side}``, e.g. ``rail_displacement_z_w1_left`` or
``wheel_rail_force_z_w3_right``. Values are SI unless a comment line says otherwise:
``# units: mm`` (every channel) or ``# units: rail_displacement_z=mm, wheel_rail_force_z=kN``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError

VARIABLES = {"rail_displacement_z": "length", "wheel_rail_force_z": "force"}
SIDES = ("left", "right")
UNITS = {"length": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6},
         "force": {"N": 1.0, "kN": 1e3, "MN": 1e6}}
_CHANNEL = re.compile(r"^(?P<var>[a-z_]+?)_w(?P<w>\d+)_(?P<side>left|right)$")


class MeasuredError(VtcdError):
    """A measured file that does not fit the run configuration or the expected layout."""


@dataclass
class Channel:
    variable: str
    wheelset: int      # 1-based
    side: str

    @property
    def name(self) -> str:
        return f"{self.variable}_w{self.wheelset}_{self.side}"

    @property
    def side_index(self) -> int:
        return SIDES.index(self.side)


@dataclass
class Measured:
    """Channels on one position axis (SI)."""

    x: np.ndarray                        # car-body centre (m), increasing
    values: dict[str, np.ndarray]        # channel name -> (n,)
    channels: list[Channel] = field(default_factory=list)
    source: str = ""

    def select(self, names) -> "Measured":
        """The channels named; a variable's name (e.g. ``rail_displacement_z``) stands for all
        of its channels in the data."""
        def expand(n):
            found = [k for k in self.values if k.startswith(n + "_w")] if n in VARIABLES else []
            return found or [n]

        names = list(dict.fromkeys(c for n in names for c in expand(n)))
        missing = [n for n in names if n not in self.values]
        if missing:
            raise MeasuredError(f"channel {missing[0]!r} is not in {self.source or 'the data'}; "
                                f"it has {', '.join(self.values)}")
        return Measured(self.x, {n: self.values[n] for n in names},
                        [c for c in self.channels if c.name in names], self.source)


def parse_channel(name: str) -> Channel:
    m = _CHANNEL.match(name)
    if not m or m["var"] not in VARIABLES or not 1 <= int(m["w"]) <= 4:
        raise MeasuredError(f"column {name!r} is not a channel name; use "
                            "{variable}_w{1-4}_{left|right} with variable "
                            f"{' or '.join(VARIABLES)}, e.g. rail_displacement_z_w1_left")
    return Channel(m["var"], int(m["w"]), m["side"])


# ------------------------------------------------------------------------------ writing
def export_measured(ds, path, variables=tuple(VARIABLES)) -> Path:
    """Write the under-wheel channels of a single-run Dataset (user coordinates) as CSV."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    x = np.asarray(ds["vehicle_position"].values, dtype=float)
    cols, names = [x], ["x"]
    for var in variables:
        arr = ds[var].transpose("time", "wheelset", "side").values
        for wi, w in enumerate(ds["wheelset"].values):
            for si, side in enumerate(ds["side"].values):
                cols.append(np.asarray(arr[:, wi, si], dtype=float))
                names.append(f"{var}_w{int(w)}_{side}")
    units = ", ".join(f"{v}={'m' if VARIABLES[v] == 'length' else 'N'}" for v in variables)
    header = f"# vtcd measured response; x = car-body centre (m)\n# units: {units}\n" + \
        ",".join(names)
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="",
               fmt="%.9g")
    return path


# ------------------------------------------------------------------------------ reading
def read_measured(path, speed: float | None = None) -> Measured:
    """A measured CSV or ``vtcd run`` netCDF; one-line errors for anything malformed."""
    path = Path(path)
    if not path.is_file():
        raise MeasuredError(f"measured file {path} does not exist")
    if path.suffix.lower() in (".nc", ".netcdf", ".cdf"):
        return _read_netcdf(path)
    return _read_csv(path, speed)


def _read_netcdf(path: Path) -> Measured:
    import xarray as xr

    try:
        opened = xr.open_dataset(path)
    except (OSError, ValueError) as exc:
        raise MeasuredError(f"{path} cannot be read as netCDF ({type(exc).__name__}); give a "
                            "`vtcd run` result or a measured CSV") from None
    with opened as ds:
        if "vehicle_position" not in ds or not any(v in ds for v in VARIABLES):
            raise MeasuredError(f"{path} is not a vtcd run result (needs vehicle_position and "
                                f"{' or '.join(VARIABLES)})")
        if "sample" in ds.dims:
            raise MeasuredError(f"{path} holds {ds.sizes['sample']} samples; give a single "
                                "`vtcd run` result")
        from tempfile import TemporaryDirectory

        with TemporaryDirectory() as tmp:
            csv = export_measured(ds, Path(tmp) / "m.csv", [v for v in VARIABLES if v in ds])
            m = _read_csv(csv, None)
    m.source = str(path)
    return m


# median |value| beyond which a channel cannot be in SI (the unit line is then missing): a
# rail under a wheel deflects about 1 mm (20 mm would be a failed track), a wheel carries
# about 70 kN (below 1 kN it has lost contact)
SI_PLAUSIBLE = {"length": ("above", 0.02, "mm", "m"), "force": ("below", 1e3, "kN", "N")}


def _read_csv(path: Path, speed: float | None) -> Measured:
    comments, header, rows = _split_lines(path)
    names = [h.strip().strip('"') for h in header.split(",")]
    index_column = names[0] in ("", "Unnamed: 0", "index")
    if index_column:       # a row-number column as pandas writes it (DataFrame.to_csv)
        names = names[1:]
        rows = [r.split(",", 1)[1] if "," in r else r for r in rows]
    if len(set(names)) != len(names):
        raise MeasuredError(f"{path}: repeated column names in {header!r}")
    try:
        data = np.array([[float(v) for v in r.split(",")] for r in rows], dtype=float)
    except ValueError as exc:
        raise MeasuredError(f"{path}: a value is not a number ({exc}); give plain decimal "
                            "numbers") from None
    if data.ndim != 2 or data.shape[1] != len(names):
        raise MeasuredError(f"{path}: every row needs {len(names)} values ({', '.join(names)})")
    if data.shape[0] < 16:
        raise MeasuredError(f"{path}: {data.shape[0]} rows; a measurement needs at least 16")
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, c = bad[0]
        raise MeasuredError(f"{path}: {names[c]} is NaN or infinite in data row {r + 1}; "
                            "remove or fill the gap before estimating")
    x = _position(path, names, data, speed)
    scales = _unit_scales(path, comments)
    values, channels = {}, []
    for i, name in enumerate(names):
        if name in ("x", "time"):
            continue
        ch = parse_channel(name)
        kind = VARIABLES[ch.variable]
        unit = scales.get(ch.variable, scales.get("*", ("", 1.0)))
        if unit[0] and unit[0] not in UNITS[kind]:
            raise MeasuredError(f"{path}: unit {unit[0]!r} does not fit {name} (a {kind}); "
                                f"use one of {', '.join(UNITS[kind])}")
        values[name] = data[:, i] * unit[1]
        if not unit[0]:
            _check_si(path, name, ch.variable, kind, values[name])
        channels.append(ch)
    if not channels:
        raise MeasuredError(f"{path}: no channel columns; add e.g. rail_displacement_z_w1_left")
    return Measured(x, values, channels, str(path))


def _check_si(path, name, variable, kind, values) -> None:
    side, limit, likely, si = SI_PLAUSIBLE[kind]
    level = float(np.median(np.abs(values)))
    if (level > limit) if side == "above" else (level < limit):
        raise MeasuredError(f"{path}: {name} has a median of {level:.4g} {si}, not a {kind} "
                            f"under a wheel in {si}; if the file is in {likely}, add the line "
                            f"'# units: {variable}={likely}' (or '# units: {likely}' if every "
                            "channel is)")


def _split_lines(path: Path):
    comments, lines = [], []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        s = line.strip()
        if not s:
            continue
        (comments if s.startswith("#") else lines).append(s)
    if not lines:
        raise MeasuredError(f"{path} is empty; expected a header line x,<channels> and rows")
    return comments, lines[0], lines[1:]


def _position(path, names, data, speed):
    if "x" in names:
        x = data[:, names.index("x")]
    elif "time" in names:
        if speed is None:
            raise MeasuredError(f"{path}: a time column needs the run's speed; give x instead")
        t = data[:, names.index("time")]
        x = (t - t[0]) * speed
    else:
        raise MeasuredError(f"{path}: no position column; the first column must be x (m) or "
                            "time (s)")
    if np.any(np.diff(x) <= 0):
        raise MeasuredError(f"{path}: the position (x or time) must increase strictly")
    return x


def _unit_scales(path, comments) -> dict[str, tuple[str, float]]:
    """``# units: mm`` -> {"*": ...}; ``# units: a=mm, b=kN`` -> per variable."""
    out: dict[str, tuple[str, float]] = {}
    for c in comments:
        body = c.lstrip("#").strip()
        if not body.lower().startswith("units:"):
            continue
        spec = body.split(":", 1)[1].strip()
        items = [s.strip() for s in spec.split(",") if s.strip()]
        for item in items:
            var, unit = item.split("=", 1) if "=" in item else ("*", item)
            var, unit = var.strip(), unit.strip()
            if unit.upper() == "SI":
                out[var] = ("", 1.0)
                continue
            factor = next((t[unit] for t in UNITS.values() if unit in t), None)
            if factor is None:
                raise MeasuredError(f"{path}: unknown unit {unit!r}; use m, mm, um, N, kN or MN")
            if var != "*" and var not in VARIABLES:
                raise MeasuredError(f"{path}: units given for {var!r}, not a measured variable "
                                    f"({', '.join(VARIABLES)})")
            out[var] = (unit, factor)
    return out


# ------------------------------------------------------------------------------ fitting
def on_records(measured: Measured, record_x: np.ndarray, length: float, pad_spacing: float):
    """The channels at the simulation's record positions (linear interpolation), and the
    mask of the records the measurement covers; errors when the sampling or extent do not fit
    the configuration."""
    x = measured.x
    dx = float(np.median(np.diff(x)))
    if dx > pad_spacing / 4:
        raise MeasuredError(f"{measured.source}: samples are {dx:.3g} m apart; resolving pads "
                            f"{pad_spacing:g} m apart needs at most {pad_spacing / 4:.3g} m "
                            "(record more often)")
    tol = max(2 * dx, 0.05)
    if x[0] < -tol or x[-1] > length + tol:
        raise MeasuredError(f"{measured.source}: x runs from {x[0]:.3f} to {x[-1]:.3f} m but "
                            f"the configuration's line is 0 to {length:g} m (line.length); "
                            "set line.length to the measured length")
    if x[-1] - x[0] < 0.5 * length:
        raise MeasuredError(f"{measured.source}: the measurement covers {x[-1] - x[0]:.3g} m of "
                            f"a {length:g} m line; set line.length to the measured length")
    mask = (record_x >= x[0] - 1e-9) & (record_x <= x[-1] + 1e-9)
    vals = {n: np.interp(record_x, x, v) for n, v in measured.values.items()}
    return vals, mask
