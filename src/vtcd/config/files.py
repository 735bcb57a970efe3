"""Reading and writing the files a run configuration uses: TOML text, value files, results.

Every reader turns a missing, undecodable or malformed file into a one-line
:class:`~vtcd.errors.ParameterError` naming the file. Results are written to a temporary file
in the target folder and renamed into place, so an interrupted write never destroys an
existing file; an existing file is replaced only when asked.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vtcd.errors import ParameterError

VALUE_FILE_SUFFIXES = (".csv", ".txt", ".npy")


def read_text(path: str | Path, what: str = "configuration file") -> str:
    """The text of a UTF-8 file (a leading byte-order mark is dropped)."""
    p = Path(path)
    if not p.exists():
        raise ParameterError(f"{what} {str(p)!r} does not exist")
    if p.is_dir():
        raise ParameterError(f"{what} {str(p)!r} is a folder; give a file")
    try:
        return p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{p}: not UTF-8 text (byte {exc.start}: {exc.reason}); save the "
                             "file as UTF-8") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a dict, with one-line errors for a missing, non-UTF-8 or malformed file."""
    return parse_toml(read_text(path), str(path))


def parse_toml(text: str, origin: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{origin}: not valid TOML ({exc})") from None


def read_values(key: str, path: Path) -> np.ndarray:
    """Numbers from a ``.csv``/``.txt`` (one value per line, or two columns: left and right
    rail) or ``.npy`` file, for the track key `key`."""
    if not path.exists():
        raise ParameterError(f"{key}: file {str(path)!r} does not exist")
    try:
        if path.suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        else:
            arr = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None, ndmin=1,
                             encoding="utf-8-sig")
    except (ValueError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{key}: cannot read numbers from {path} ({_short(exc)}); expected "
                             "one value per line (per pad or element), or two columns (left, "
                             "right rail)") from None
    if arr.ndim > 2 or (arr.ndim == 2 and arr.shape[1] != 2):
        raise ParameterError(f"{key}: {path} holds an array of shape {arr.shape}; expected one "
                             "value per line, or two columns (left, right rail)")
    return np.asarray(arr, dtype=float)


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:160]


# --------------------------------------------------------------------------------------------
# Output files
# --------------------------------------------------------------------------------------------


def check_output(path: str | Path, suffixes: tuple[str, ...], overwrite: bool,
                 what: str = "output") -> Path:
    """Check before computing that `path` can be written: its suffix is one of `suffixes`, it is
    not a folder, its folder can be created and written, and it does not exist unless
    `overwrite`. Returns the path."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ParameterError(f"{what} {str(p)!r}: use a name ending in "
                             f"{' or '.join(suffixes)}")
    if p.is_dir() and p.suffix.lower() != ".zarr":
        raise ParameterError(f"{what} {str(p)!r} is a folder; give a file name")
    if p.exists() and not overwrite:
        raise ParameterError(f"{what} {str(p)!r} exists; pass --overwrite to replace it")
    folder = _existing_parent(p.parent)
    if not folder.is_dir() or not _can_create_in(folder):
        raise ParameterError(f"{what} {str(p)!r}: cannot write into {str(folder)!r}; choose a "
                             "writable folder")
    return p


def _can_create_in(folder: Path) -> bool:
    """Whether a file can be created in `folder` (tried, since permission bits do not tell
    about read-only or virtual file systems, nor for the superuser)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _existing_parent(folder: Path) -> Path:
    folder = folder.absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def _file_mode(path: Path) -> int:
    """The mode a replaced file had, else that of a new file under the process umask."""
    if path.exists():
        return path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside `path`, then rename it onto `path`
    (an interrupted write leaves any previous file intact)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=f".part{p.suffix}", dir=p.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, _file_mode(p))  # mkstemp makes it private; give the usual mode
        os.replace(tmp_path, p)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    return p
