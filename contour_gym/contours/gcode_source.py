"""Reading a G-code program's source: a file (``path=``), the text (``text=``) or the older
positional ``source`` (a path or the text, told apart by the rule in gcode.py's docstring).
Files are read as bytes and decoded as UTF-8 (a leading byte-order mark is dropped)."""
from __future__ import annotations

import os
from typing import Union

__all__ = ["program_source", "read_program", "PATH_SUFFIXES"]

#: file name endings that G-code text cannot hold, which mark a one-line str as a path
PATH_SUFFIXES = (".nc", ".ngc", ".gcode", ".gc", ".tap", ".cnc", ".txt", ".iso", ".mpf", ".eia")


def _decode(data: bytes, what: str) -> str:
    try:
        return data.decode("utf-8-sig")  # UTF-8; a leading BOM is not program text
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} is not valid UTF-8: {exc}") from None


def _read_file(path) -> str:
    name = os.fspath(path)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    if os.path.isdir(name):
        raise ValueError(f"G-code file {name!r} is a folder, not a program")
    if not os.path.isfile(name):
        raise ValueError(f"G-code file {name!r} does not exist")
    try:
        with open(name, "rb") as fh:
            return _decode(fh.read(), f"G-code file {name!r}")
    except OSError as exc:
        raise ValueError(f"G-code file {name!r} cannot be read: {exc.strerror or exc}") from None


def _looks_like_path(source: str) -> bool:
    if source.strip().lower().endswith(PATH_SUFFIXES):
        return True
    # a separator outside a comment: G-code words cannot hold one, a comment ( or ; may
    return ("/" in source or "\\" in source) and "(" not in source and ";" not in source


def program_source(source: Union[str, bytes, os.PathLike, None] = None, *,
                   path: Union[str, os.PathLike, None] = None,
                   text: Union[str, bytes, None] = None) -> tuple[str, Union[str, None]]:
    """(program text, the file it was read from or None for text): see gcode.py's module docstring
    for ``path=``, ``text=`` and the positional ``source``."""
    given = [name for name, value in (("source", source), ("path", path), ("text", text)) if value is not None]
    if len(given) != 1:
        raise ValueError(f"give the G-code program one way: a path= (a file), text= (the program text) or "
                         f"the positional source; got {', '.join(given) if given else 'none'}")
    if path is not None:
        if not isinstance(path, (str, os.PathLike)):
            raise ValueError(f"G-code path = {path!r} must be a str or os.PathLike naming a file, "
                             f"not {type(path).__name__} (program text goes in text=)")
        return _read_file(path), os.fspath(path)
    if text is not None:
        if isinstance(text, (bytes, bytearray)):
            return _decode(bytes(text), "G-code bytes"), None
        if not isinstance(text, str):
            raise ValueError(f"G-code text = {text!r} must be a str or bytes, not {type(text).__name__}")
        return text, None
    if isinstance(source, (bytes, bytearray)):
        return _decode(bytes(source), "G-code bytes"), None
    if isinstance(source, os.PathLike):
        return _read_file(source), os.fspath(source)
    if not isinstance(source, str):
        raise TypeError(f"G-code source must be a path, str or bytes, not {type(source).__name__}")
    if os.path.isfile(source):  # a file, whatever its name holds (a newline too)
        return _read_file(source), source
    if "\n" in source or "\r" in source:
        return source, None
    if _looks_like_path(source):
        raise ValueError(f"G-code source {source!r} names no file (it is a path, by its '/', '\\' or "
                         f"suffix, and no such file exists); if it is program text, pass text={source!r}")
    return source, None


def read_program(source: Union[str, bytes, os.PathLike, None] = None, *,
                 path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> str:
    """Return the program text: of ``path=`` (a file), of ``text=`` (the text itself), or of the
    positional ``source`` (a path or the text, by the rule of gcode.py's module docstring)."""
    return program_source(source, path=path, text=text)[0]
