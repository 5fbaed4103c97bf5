"""Reading input text files with the package's error convention (InputError naming the file)."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError


def read_text(path: str | os.PathLike) -> str:
    """The file's UTF-8 text; InputError '<path>: file not found' / 'cannot read ...' otherwise."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", where=str(path)) from None
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror or err.__class__.__name__}", where=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("not a text file (UTF-8 decoding failed)", where=str(path)) from None
