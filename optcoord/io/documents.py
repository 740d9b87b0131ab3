"""Reading the files a user gives: bounded in size, regular files only, decoded, parsed.

Every file optcoord reads (problem and campaign files, records, run directories, a campaign's
``campaign.json``) goes through :func:`read_bytes`:

* the path is inspected *before* it is opened: a FIFO, a socket or a device is refused, so a
  named pipe never blocks the command and ``/dev/zero`` is never read;
* it is then opened without following a FIFO's blocking open (``O_NONBLOCK``) and checked again
  on the open descriptor, so a file swapped for a pipe in between is refused too;
* nothing is read past the limit (``file_bytes`` for problem files, ``record_bytes`` for
  records, :mod:`optcoord.limits`): the size is checked on the open file, and the read itself is
  bounded.

Text is UTF-8; a leading UTF-8 byte-order mark (which some editors write) is accepted and
dropped, a UTF-16 file is refused with a message saying so.  JSON objects may not repeat a key
(the standard leaves it open; Python keeps the last silently), and TOML refuses repeats itself.
Every failure is a :class:`~optcoord.errors.SpecError` naming the file: not UTF-8, not valid
TOML/JSON, nested too deeply, a number Python cannot hold.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from optcoord import limits
from optcoord.errors import SpecError

__all__ = [
    "decode_text",
    "open_regular",
    "parse_json",
    "read_bytes",
    "read_document",
    "read_json",
]

_BOM = b"\xef\xbb\xbf"
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")


def read_document(path: str | Path) -> Any:
    """The parsed contents of a ``.toml`` or ``.json`` file (tables as dicts)."""
    name = str(path)
    suffix = Path(path).suffix.lower()
    if suffix not in (".json", ".toml"):
        raise SpecError(name, "", "expected a .toml or .json problem file")
    text = decode_text(read_bytes(path), name)
    if suffix == ".json":
        return parse_json(text, name)
    return _parsed(
        tomllib.loads, text, name, tomllib.TOMLDecodeError, lambda e: f"not valid TOML: {e}"
    )


def read_json(path: str | Path, limit: str = "file_bytes") -> Any:
    """The parsed contents of a JSON file, read as :func:`read_bytes` reads (bounded by the
    limit ``limit``) and parsed as :func:`parse_json` parses."""
    name = str(path)
    return parse_json(decode_text(read_bytes(path, limit), name), name)


def decode_text(raw: bytes, name: str) -> str:
    """``raw`` as UTF-8 text, without a leading byte-order mark.

    Raises
    ------
    SpecError
        For UTF-16 text or bytes that are not UTF-8, naming the file.
    """
    if raw.startswith(_UTF16_BOMS):
        raise SpecError(name, "", "the file is UTF-16 text: save it as UTF-8")
    try:
        return raw.removeprefix(_BOM).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(name, "", f"the file is not UTF-8 text (byte {exc.start})") from exc


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def parse_json(text: str, name: str) -> Any:
    """Parse JSON text, refusing an object that repeats a key.

    Raises
    ------
    SpecError
        Naming the file and the line, or the repeated key.
    """

    def loads(text: str) -> Any:
        return json.loads(text, object_pairs_hook=_unique_keys)

    def describe(exc: Any) -> str:
        return f"not valid JSON: {exc.msg} (line {exc.lineno})"

    return _parsed(loads, text, name, json.JSONDecodeError, describe)


def _parsed(
    loads: Callable[[str], Any],
    text: str,
    name: str,
    fault: type[Exception],
    describe: Callable[[Any], str],
) -> Any:
    """``loads(text)``, every failure a SpecError naming the file (``fault``: the format's own
    syntax error, told by ``describe``)."""
    try:
        return loads(text)
    except _DuplicateKey as exc:
        raise SpecError(name, str(exc), "the key appears twice in one object") from None
    except fault as exc:
        raise SpecError(name, "", describe(exc)) from exc
    except (RecursionError, MemoryError) as exc:
        raise SpecError(name, "", "nested too deeply to read") from exc
    except ValueError as exc:  # e.g. an integer literal beyond Python's 4300-digit limit
        raise SpecError(name, "", f"cannot read a value ({exc})") from exc


def _kind(mode: int) -> str | None:
    """What a non-regular file is, or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def open_regular(path: str | Path) -> BinaryIO:
    """A regular file opened for binary reading, refusing a FIFO, socket or device before it is
    opened and again on the open descriptor (a file swapped for a pipe in between).

    Raises
    ------
    SpecError
        Naming the file: missing, unreadable or not a regular file.
    """
    name = str(path)
    try:
        kind = _kind(os.stat(path).st_mode)
        if kind is not None:
            raise SpecError(name, "", f"is {kind}, not a regular file: refused unread")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise SpecError(name, "", f"cannot read the file ({exc.strerror or exc})") from None
    handle = os.fdopen(fd, "rb")
    kind = _kind(os.fstat(fd).st_mode)
    if kind is not None:
        handle.close()
        raise SpecError(name, "", f"is {kind}, not a regular file: refused unread")
    return handle


def read_bytes(path: str | Path, limit: str = "file_bytes") -> bytes:
    """The bytes of a regular file (:func:`open_regular`), refusing (before reading) one above
    the limit ``limit`` (``file_bytes`` for problem files, ``record_bytes`` for records).

    The read is bounded by ``limit + 1`` bytes whatever the file reports.

    Raises
    ------
    SpecError
        Naming the file: missing, unreadable, not a regular file, or too large.
    """
    name = str(path)
    bound = int(getattr(limits.current(), limit))
    too_big = (
        f"the file is larger than the limit {limit} = {bound} bytes "
        f"(raise it with --limit {limit}=VALUE)"
    )
    with open_regular(path) as handle:
        if os.fstat(handle.fileno()).st_size > bound:
            raise SpecError(name, "", too_big)
        try:
            raw = handle.read(bound + 1)
        except OSError as exc:
            raise SpecError(name, "", f"cannot read the file ({exc.strerror or exc})") from None
    if len(raw) > bound:
        raise SpecError(name, "", too_big)
    return raw
