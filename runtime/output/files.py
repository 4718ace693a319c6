"""Output paths, checked before any long work starts.

A run writes its trace while it runs and its joint samples, BVH, pictures and video at
the end; a report draws its timeline after reading the whole trace. A path that cannot be
written is refused before that work, by ``check_writable``, which leaves no file behind
and changes none.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from runtime.base.errors import InputError


def check_writable(path: str | Path, option: str, suffixes: Sequence[str] = ()) -> Path:
    """``path`` as a Path if a file can be written there; InputError naming ``option`` and the fix otherwise.

    suffixes: the endings allowed (lowercase, with the dot); empty: any. The path must not be a folder;
    an existing file must open for writing (opened to append, so nothing in it changes); for a new file,
    its folder must exist or be creatable and take a new file: a temporary file is made there and
    removed, and folders made for the test are removed again.
    """
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}, "
                         f"e.g. {path.with_suffix(suffixes[0]) if path.name else 'out' + suffixes[0]}")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder; give the path of a file in it, "
                         f"e.g. {path / ('out' + (suffixes[0] if suffixes else ''))}")
    try:
        if path.exists():
            os.close(os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK))
        else:
            _try_new_file(path.parent)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror or exc}); "
                         "choose a path in a folder you can write to") from None
    return path


def _try_new_file(folder: Path) -> None:
    """Make and remove a temporary file in ``folder``, creating the folder (and removing it again) if need be."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        if folder.parent == folder:
            break
        folder = folder.parent
    if missing and not folder.is_dir():
        raise NotADirectoryError(20, f"{folder} is a file, not a folder")
    try:
        for made in reversed(missing):
            made.mkdir()
        handle, name = tempfile.mkstemp(dir=missing[0] if missing else folder, prefix=".amble-")
        os.close(handle)
        os.unlink(name)
    finally:
        for made in missing:  # deepest first
            if made.is_dir():
                made.rmdir()
