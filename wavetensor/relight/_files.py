"""Input files of the relighting application: only regular files are opened (issue 20).

A named pipe (FIFO) given as a map or a mesh would block the reader forever, and a device or
a socket is no image; :func:`check_regular_file` stats the path (following symbolic links)
and refuses anything but a regular file *before* any reader opens it.

A private helper of ``wavetensor.relight`` until the core's size-limited regular-file
opener lands; it does what ``wavetensor._validation.check_input_file`` does, plus the
file-type check.
"""
from __future__ import annotations

import os
import stat

__all__ = ["check_regular_file", "file_type_name"]


def file_type_name(mode):
    """What a ``st_mode`` is, in words ("a directory", "a named pipe (FIFO)", ...)."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_regular_file(path, extensions, kind, what):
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
        raise ValueError(f"{what} {path!r} is {file_type_name(st.st_mode)}, not a regular "
                         f"file; refused before opening it (give {article} {kind} file)")
    return path, ext
