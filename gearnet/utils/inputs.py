"""Input files and values: one clear line for a path that cannot be read as a file, and values
shown in messages as the user wrote them (:func:`shown`: ``nan``, not ``np.float64(nan)``).

``pathlib.Path.exists()`` is False for a missing file, for a broken symbolic link and for a
symbolic-link loop alike, and a pipe or a device (``/dev/stdin``) looks like an empty file
(``st_size`` 0).  :func:`check_input_file` tells them apart, so the reader of a recording, a
checkpoint, a store or a manifest can say what is wrong with the path it was given.
"""

from __future__ import annotations

import errno
import os
import pathlib
import stat

__all__ = ["check_input_file", "shown"]


def shown(value) -> str:
    """``repr(value)`` with numpy scalars and arrays as the plain Python values they hold.

    Examples
    --------
    >>> import numpy as np
    >>> shown(np.float64("nan")), shown(np.int64(3)), shown(np.array([1.5, 2.0])), shown("a")
    ('nan', '3', '[1.5, 2.0]', "'a'")
    """
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        value = value.tolist()
    return repr(value)


def check_input_file(path: str | os.PathLike, what: str = "file") -> pathlib.Path:
    """``path`` if it names a readable regular file (through links), else an error naming it.

    ``FileNotFoundError``: missing, or a symbolic link to a missing file.  ``ValueError``: a
    symbolic-link loop, a folder, a pipe, socket or device.  ``PermissionError``: not readable.
    """
    path = pathlib.Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ValueError(f"{what} {path} is a symbolic link loop (a link that points back to "
                             "itself); expected a file") from None
        if exc.errno == errno.EACCES:
            raise PermissionError(f"{what} {path}: permission denied") from None
        if os.path.islink(path):
            raise FileNotFoundError(f"{what} {path} is a symbolic link to {os.readlink(path)}, which "
                                    "does not exist") from None
        raise FileNotFoundError(f"{what} {path} does not exist") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {path} is a folder, expected a file")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a pipe (e.g. /dev/stdin or a shell redirection)" if stat.S_ISFIFO(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "a device")
        raise ValueError(f"{what} {path} is {kind}, not a regular file: gearnet reads it from a file "
                         "(its format comes from the file name); save the data to a file first")
    if not os.access(path, os.R_OK):
        raise PermissionError(f"{what} {path}: permission denied (not readable)")
    return path
