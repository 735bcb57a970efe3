"""Measured irregularity profiles in CSV files."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.irregularity.profile import QUANTITIES, RAIL_COLUMNS, Irregularity
from vtcd.irregularity.spectra import COMPONENTS

#: A measured value above this (m) is refused: in a file declared in metres it is taken for
#: millimetres, in one declared in millimetres for a spike.
MM_SUSPECT_LIMIT = 0.05


# --------------------------------------------------------------------------------------------
# CSV files
# --------------------------------------------------------------------------------------------

_UNITS_RE = re.compile(r"\bunits\s*[:=]\s*(mm|m)\b", re.IGNORECASE)
_UNIT_SCALE = {"m": 1.0, "mm": 1e-3}


def write_csv(irr: Irregularity, path) -> Path:
    """Write ``x`` and the four components and the per-rail values, in metres, with a
    ``# units: m`` line and a provenance line (read back by :func:`read_csv`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    a = irr.attrs
    prov = ", ".join(f"{k}={a[k]}" for k in ("source", "spectrum", "seed", "wavelength_min",
                                             "wavelength_max", "file") if k in a)
    cols = ["x", *COMPONENTS, *RAIL_COLUMNS]
    data = np.column_stack([irr.x] + [irr.values(c) for c in cols[1:]])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# vtcd track irregularity; units: m; x along the track; z positive downwards, "
                 "y positive to the right; z_left = vertical - cross_level/2, z_right = vertical "
                 "+ cross_level/2, y_left = alignment - gauge/2, y_right = alignment + gauge/2\n")
        fh.write(f"# {prov}\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    return path


def read_csv(path, units: str | None = None, dx: float | None = None) -> Irregularity:
    """Read a measured irregularity profile from a CSV file.

    Format: comma-separated; lines starting with ``#`` are comments, and a comment line before
    the header may declare the units of the irregularity values, ``# units: mm`` or
    ``# units: m`` (default m; ``x`` is always in metres). The first other line is the header,
    naming the columns: ``x`` (required, m along the track, strictly increasing) and any of
    ``vertical``, ``alignment``, ``cross_level``, ``gauge``, or per-rail pairs ``z_left,
    z_right`` and ``y_left, y_right`` (which become v = (z_l + z_r)/2, c = z_r - z_l,
    a = (y_l + y_r)/2, g = y_r - y_l; both a component and its pair may be given if they
    agree, as in files this module writes). Absent irregularities are zero. Signs as in the
    module docstring.

    ``units`` ('m' or 'mm') overrides a file without a units line and must agree with one that
    has it. A value above 0.05 m in magnitude in a file read as metres is refused as probable
    millimetres. A non-uniform x is resampled (linear interpolation) to a uniform grid of
    spacing ``dx`` (default: the median spacing), as is a uniform one when ``dx`` is given and
    differs. Every problem is one VtcdError line naming the file, the line and what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise VtcdError(f"{path}: irregularity file does not exist")
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError:
        raise VtcdError(f"{path}: not a text (UTF-8) CSV file") from None
    if units is not None and units not in _UNIT_SCALE:
        raise VtcdError(f"units {units!r} are not valid; use 'm' or 'mm'")
    file_units, header, header_line, rows = None, None, 0, []
    for no, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _UNITS_RE.search(line)
            if m and header is None:
                u = m.group(1).lower()
                if file_units is not None and u != file_units:
                    raise VtcdError(f"{path}, line {no}: units declared twice ({file_units} "
                                    f"and {u})")
                file_units = u
            continue
        if header is None:
            header, header_line = _parse_header(path, no, line), no
            continue
        rows.append((no, line))
    if header is None:
        raise VtcdError(f"{path}: no header row; the first non-comment line must name the "
                        "columns, e.g. 'x,vertical,alignment,cross_level,gauge'")
    if units is not None and file_units is not None and units != file_units:
        raise VtcdError(f"{path}: the file declares units {file_units} but units {units} were "
                        "asked; drop one of them")
    unit = units or file_units or "m"
    if len(rows) < 2:
        raise VtcdError(f"{path}: {len(rows)} data row(s) after the header on line "
                        f"{header_line}; a profile needs at least two")
    data = np.empty((len(rows), len(header)))
    prev_x = None
    for r, (no, line) in enumerate(rows):
        fields = [s.strip() for s in line.split(",")]
        if len(fields) != len(header):
            raise VtcdError(f"{path}, line {no}: {len(fields)} values, the header has "
                            f"{len(header)} columns ({','.join(header)})")
        for j, (name, s) in enumerate(zip(header, fields)):
            try:
                v = float(s)
            except ValueError:
                raise VtcdError(f"{path}, line {no}, column {name!r}: {s!r} is not a "
                                "number") from None
            if not math.isfinite(v):
                raise VtcdError(f"{path}, line {no}, column {name!r}: {s} is not a finite "
                                "value (NaN or inf); fill or cut the gap first")
            data[r, j] = v
        xv = data[r, header.index("x")]
        if prev_x is not None and not xv > prev_x:
            raise VtcdError(f"{path}, line {no}: x = {xv:g} m does not increase (previous "
                            f"row: {prev_x:g} m); x must increase strictly")
        prev_x = xv
    scale = _UNIT_SCALE[unit]
    cols = {name: data[:, j] for j, name in enumerate(header)}
    if unit == "m":
        for name in header:
            if name == "x":
                continue
            big = np.flatnonzero(np.abs(cols[name]) > MM_SUSPECT_LIMIT)
            if big.size:
                no = rows[big[0]][0]
                raise VtcdError(
                    f"{path}, line {no}, column {name!r}: {cols[name][big[0]]:g} exceeds "
                    f"{MM_SUSPECT_LIMIT:g} m in magnitude; the file looks like millimetres: add "
                    "a '# units: mm' line or read it with units='mm' (--units mm)")
    else:
        for name in header:
            big = np.flatnonzero(np.abs(cols[name]) * scale > MM_SUSPECT_LIMIT) \
                if name != "x" else ()
            if len(big):
                no = rows[big[0]][0]
                raise VtcdError(
                    f"{path}, line {no}, column {name!r}: {cols[name][big[0]]:g} mm exceeds "
                    f"{MM_SUSPECT_LIMIT * 1e3:g} mm in magnitude, more than any track "
                    "irregularity; fix the value (a spike or a unit slip)")
    x = cols.pop("x")
    vals = {name: v * scale for name, v in cols.items()}
    comps = _components_from_columns(path, vals, [no for no, _ in rows])
    # resample to a uniform grid where needed
    d = np.diff(x)
    h = float(np.median(d)) if dx is None else float(dx)
    if not (math.isfinite(h) and h > 0):
        raise VtcdError(f"{path}: resampling spacing dx = {h:g} m is not positive")
    uniform = bool(np.all(np.abs(d - h) <= 1e-6 * h))
    attrs = {"source": "file", "file": str(path), "units_in_file": unit, "resampled": False}
    if not uniform:
        n = int(math.floor((x[-1] - x[0]) / h + 1e-9)) + 1
        if n < 2:
            raise VtcdError(f"{path}: dx = {h:g} m is longer than the profile "
                            f"({x[-1] - x[0]:g} m)")
        xu = x[0] + h * np.arange(n)
        comps = {c: np.interp(xu, x, v) for c, v in comps.items()}
        x = xu
        attrs["resampled"] = True
    return Irregularity(x, comps["vertical"], comps["alignment"], comps["cross_level"],
                        comps["gauge"], attrs=attrs)


def _parse_header(path: Path, no: int, line: str) -> list[str]:
    names = [s.strip().lower() for s in line.split(",")]
    allowed = ("x", *QUANTITIES)
    for name in names:
        if name not in allowed:
            hint = " (is the header row missing?)" if _is_number(name) else ""
            raise VtcdError(f"{path}, line {no}: column {name!r} is not known{hint}; use x and "
                            f"any of {', '.join(QUANTITIES)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise VtcdError(f"{path}, line {no}: column {dup[0]!r} appears twice")
    if "x" not in names:
        raise VtcdError(f"{path}, line {no}: missing column 'x' (m along the track)")
    if len(names) < 2:
        raise VtcdError(f"{path}, line {no}: no irregularity column; give any of "
                        f"{', '.join(QUANTITIES)}")
    for a, b in (("z_left", "z_right"), ("y_left", "y_right")):
        if (a in names) != (b in names):
            have, miss = (a, b) if a in names else (b, a)
            raise VtcdError(f"{path}, line {no}: column {have!r} without {miss!r}; per-rail "
                            "columns come in left/right pairs")
    return names


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _components_from_columns(path, vals: dict, line_numbers) -> dict[str, np.ndarray]:
    n = len(line_numbers)
    derived = {}
    if "z_left" in vals:
        derived["vertical"] = 0.5 * (vals["z_left"] + vals["z_right"])
        derived["cross_level"] = vals["z_right"] - vals["z_left"]
    if "y_left" in vals:
        derived["alignment"] = 0.5 * (vals["y_left"] + vals["y_right"])
        derived["gauge"] = vals["y_right"] - vals["y_left"]
    comps = {}
    for c in COMPONENTS:
        if c in vals and c in derived:
            bad = np.flatnonzero(np.abs(vals[c] - derived[c])
                                 > 1e-9 + 1e-6 * np.abs(derived[c]))
            if bad.size:
                pair = "z_left/z_right" if c in ("vertical", "cross_level") else "y_left/y_right"
                raise VtcdError(f"{path}, line {line_numbers[bad[0]]}: column {c!r} disagrees "
                                f"with {pair} ({vals[c][bad[0]]:g} vs {derived[c][bad[0]]:g} m);"
                                " give one of them")
        comps[c] = vals.get(c, derived.get(c, np.zeros(n)))
    return comps
