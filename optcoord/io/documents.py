"""Reading a problem file's text: bounded in size, decoded, parsed as TOML or JSON.

Nothing is read past the ``file_bytes`` limit (:mod:`optcoord.limits`), checked on the open
file before reading and again while reading, so a device or a pipe that reports no size
(``/dev/zero``) is refused too.  Every failure is a :class:`~optcoord.errors.SpecError` naming
the file: not UTF-8, not valid TOML/JSON, nested too deeply, a number Python cannot hold.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any

from optcoord import limits
from optcoord.errors import SpecError

__all__ = ["read_bytes", "read_document"]


def read_document(path: str | Path) -> Any:
    """The parsed contents of a ``.toml`` or ``.json`` file (tables as dicts)."""
    name = str(path)
    suffix = Path(path).suffix.lower()
    if suffix not in (".json", ".toml"):
        raise SpecError(name, "", "expected a .toml or .json problem file")
    raw = read_bytes(path)
    try:
        text = raw.decode("utf-8")
        data = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise SpecError(name, "", "the file is not UTF-8 text") from exc
    except json.JSONDecodeError as exc:
        raise SpecError(name, "", f"not valid JSON: {exc.msg} (line {exc.lineno})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(name, "", f"not valid TOML: {exc}") from exc
    except (RecursionError, MemoryError) as exc:
        raise SpecError(name, "", "nested too deeply to read") from exc
    except ValueError as exc:  # e.g. an integer literal beyond Python's 4300-digit limit
        raise SpecError(name, "", f"cannot read a value ({exc})") from exc
    return data


def read_bytes(path: str | Path, limit: str = "file_bytes") -> bytes:
    """The file's bytes, refusing (before reading) a file above the limit ``limit``
    (``file_bytes`` for problem files, ``record_bytes`` for records).

    The size is checked on the open file and the read is bounded too, so a device or a pipe
    (``/dev/zero``) that reports no size is refused after ``bound + 1`` bytes, not read
    to exhaustion.
    """
    name = str(path)
    bound = int(getattr(limits.current(), limit))
    too_big = (
        f"the file is larger than the limit {limit} = {bound} bytes "
        f"(raise it with --limit {limit}=VALUE)"
    )
    try:
        with Path(path).open("rb") as handle:
            if os.fstat(handle.fileno()).st_size > bound:
                raise SpecError(name, "", too_big)
            raw = handle.read(bound + 1)
    except IsADirectoryError:
        raise SpecError(name, "", "is a directory, not a file") from None
    except OSError as exc:
        raise SpecError(name, "", f"cannot read the file ({exc.strerror or exc})") from exc
    if len(raw) > bound:
        raise SpecError(name, "", too_big)
    return raw
