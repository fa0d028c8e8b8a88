"""Reading a NumPy .npz archive that a user names, with one clear error for anything else. No ROS import."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from radarpose_ros.core.errors import RadarposeError


class NpzError(RadarposeError, ValueError):
    """A file that is not the .npz it should be; the message names the file and the cause."""


def read_npz(path: str | Path, required: tuple[str, ...], what: str) -> dict[str, np.ndarray]:
    """Every array of the archive ``path``, read into memory (never unpickled).

    Raises:
        NpzError: no such file; not a readable .npz (a truncated or empty file, random bytes: NumPy's
            advice to load it as a pickle does not reach the user); or no array of a ``required`` name
            ("not a {what}: no ...").
    """
    path = Path(path)
    if not path.is_file():
        raise NpzError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, EOFError, zipfile.BadZipFile, ValueError) as error:
        cause = ("neither a zip archive nor NumPy data" if "pickle" in str(error)
                 else str(error).splitlines()[0][:120] or type(error).__name__)
        raise NpzError(f"{path}: not a readable .npz ({cause})") from None
    missing = [name for name in required if name not in arrays]
    if missing:
        raise NpzError(f"{path}: not a {what}: no {', '.join(missing)} "
                       f"(it has {', '.join(sorted(arrays)) or 'nothing'})")
    return arrays
