"""Input checks shared by the public functions: each error names the argument and the fix."""
from __future__ import annotations

import numpy as np

__all__ = ["check_grid", "check_levels", "check_layout", "check_finite", "check_input_file",
           "log2_exact", "open_regular_file", "read_regular_file", "check_path_arg"]

LAYOUTS = ("nonstandard", "standard")


def log2_exact(n, what="n"):
    """log2 of a power of two n >= 2, or a ValueError that says how to fix it."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"{what} must be an integer power of two, got {n!r}")
    n = int(n)
    if n < 2 or n & (n - 1):
        lower = 1 << max(1, n.bit_length() - 1) if n >= 2 else 2
        raise ValueError(f"{what} = {n} is not a power of two >= 2; resample or pad the signal "
                         f"to {lower} or {lower * 2} samples per axis")
    return n.bit_length() - 1


def check_grid(shape, what="shape"):
    """Normalise a grid shape to a tuple (n,), (n, n) or (6, n, n); return (shape, n, J)."""
    if isinstance(shape, (int, np.integer)) and not isinstance(shape, bool):
        shape = (int(shape),)
    try:
        entries = tuple(shape)
    except TypeError:
        raise TypeError(f"{what} must be an int or a tuple (n,), (n, n) or (6, n, n), "
                        f"got {shape!r}") from None
    for s in entries:
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)):
            raise TypeError(f"{what} = {shape!r} must contain integers only, got {s!r}")
    shape = tuple(int(s) for s in entries)
    if len(shape) == 1:
        n = shape[0]
    elif len(shape) == 2:
        if shape[0] != shape[1]:
            raise ValueError(f"{what} = {shape}: 2-D grids must be square (n, n)")
        n = shape[0]
    elif len(shape) == 3:
        if shape[0] != 6 or shape[1] != shape[2]:
            raise ValueError(f"{what} = {shape}: a cube map has shape (6, n, n)")
        n = shape[1]
    else:
        raise ValueError(f"{what} = {shape}: expected (n,), (n, n) or a cube map (6, n, n)")
    J = log2_exact(n, f"{what} side")
    return shape, n, J


def check_levels(levels, J, what="levels"):
    if levels is None:
        return J
    if isinstance(levels, (bool, np.bool_)) or not isinstance(levels, (int, np.integer)):
        raise TypeError(f"{what} must be an integer between 0 and {J}, got {levels!r}")
    levels = int(levels)
    if not 0 <= levels <= J:
        raise ValueError(f"{what} = {levels} is out of range: a grid of side {1 << J} allows "
                         f"0 <= levels <= {J} (None means {J})")
    return levels


def check_layout(layout):
    if layout not in LAYOUTS:
        raise ValueError(f"layout = {layout!r} is unknown; use 'nonstandard' (Ng et al., default) "
                         f"or 'standard'")
    return layout


def check_finite(x, what="x"):
    if not np.all(np.isfinite(x)):
        bad = int(np.count_nonzero(~np.isfinite(x)))
        raise ValueError(f"{what} contains {bad} NaN or Inf value(s); replace them "
                         f"(e.g. numpy.nan_to_num) before transforming")


def check_path_arg(path, what):
    """``os.fspath(path)``, refusing an empty path (``""`` would mean the working directory)."""
    import os

    try:
        text = os.fspath(path)
    except TypeError:
        raise TypeError(f"{what} must be a path (str or os.PathLike), got {path!r}") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text.strip():
        raise ValueError(f"{what} = {text!r} is an empty path; give a folder or file name "
                         f"(use '.' for the working directory)")
    return text


def check_input_file(path, extensions, kind, what):
    """An existing regular file with one of ``extensions``: returns (path, lower-case extension).

    Parameters
    ----------
    path : str or os.PathLike
    extensions : tuple of str
        Accepted extensions, lower case with the dot.
    kind : str
        The file type in the error ("image", "mesh").
    what : str
        The file itself ("environment map", "mesh file").

    Raises
    ------
    ValueError
        An empty path, an unsupported extension, or a path that is not a regular file (a
        FIFO, a device, a socket, a directory), checked before the file is opened.
    FileNotFoundError
        Nothing at ``path``.
    """
    import os
    import stat

    path = os.fspath(path)
    if not path.strip():
        raise ValueError(f"{what}: the path is empty; give a {kind} file")
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise ValueError(f"{path!r}: unsupported {kind} type {ext or '(none)'}; "
                         f"use one of {', '.join(extensions)}")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path!r} does not exist") from None
    except OSError as exc:
        raise OSError(f"{what} {path!r} cannot be read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        article = "an" if kind[:1] in ("a", "e", "i", "o", "u") else "a"
        raise ValueError(f"{what} {path!r} is {_file_kind(st.st_mode)}, not a regular "
                         f"file; refused before opening it (give {article} {kind} file)")
    return path, ext


# ---------------------------------------------------------------------------------------
# Reading input files: regular files only, with a size limit
# ---------------------------------------------------------------------------------------
def _file_kind(mode):
    import stat

    for test, name in ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a plain file"


def open_regular_file(path, max_bytes, what="file", error=ValueError, label=None):
    """Open ``path`` for binary reading only if it is a regular file of at most ``max_bytes``.

    The one place the package opens a file it did not write (cache entries, database
    manifests, spec files; maps and meshes may use it too).  The path is ``os.stat``-ed
    first, so a FIFO, a device (``/dev/zero``, also through a symlink), a socket or a folder
    is refused before it is opened; the open itself is non-blocking (a FIFO swapped in
    meanwhile cannot hang the reader) and the opened descriptor is checked again with
    ``fstat``.  The limit bounds what :func:`read_regular_file` reads, whatever the size
    the file claims.

    Parameters
    ----------
    path : path-like
        The file.
    max_bytes : int
        Largest size accepted.
    what : str
        What the file is, for the messages ("spec", "database manifest").
    error : type
        Exception class raised for a file that is refused (a ``ValueError`` subclass).
    label : str, optional
        Subject of the messages (default ``"<what> '<path>'"``; ``"it"`` where the caller's
        message names the file already).

    Returns
    -------
    file object
        Opened ``"rb"``, blocking again.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    error
        Not a regular file, or larger than ``max_bytes``.
    """
    import os
    import stat

    name = os.fspath(path)
    if name == "":
        raise error(f"{what} path is empty; give the path of a file")
    label = label or f"{what} {name!r}"

    def check(st):
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{label} is {_file_kind(st.st_mode)}, not a regular file (FIFOs, "
                        f"devices and folders are never read); give a regular file")
        if st.st_size > max_bytes:
            raise error(f"{label} has {st.st_size} bytes, above the limit of {max_bytes} "
                        f"bytes for a {what}")

    check(os.stat(name))
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(name, flags)
    try:
        check(os.fstat(fd))
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular_file(path, max_bytes, what="file", error=ValueError, label=None) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (see :func:`open_regular_file`).

    At most ``max_bytes + 1`` bytes are read, so a file that grows while it is read (or
    claims a smaller size than it has) is refused too, never read to exhaustion.
    """
    import os

    with open_regular_file(path, max_bytes, what, error, label) as fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(f"{label or f'{what} {os.fspath(path)!r}'} has more than {max_bytes} "
                    f"bytes, the limit for a {what}")
    return data
