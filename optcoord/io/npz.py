"""Reading an NPZ archive a user gives (a record, a run directory's ``run.npz``), bounded.

:func:`read_npz` looks at everything before it unpacks anything:

* the archive's directory: every member must be an ``.npy`` array, and the members' declared
  uncompressed sizes must add up to at most the limit named (:mod:`optcoord.limits`), so a
  small file that unpacks to gigabytes is refused unread;
* each member's ``.npy`` header: an object dtype (a pickle) is refused, and the bytes the header
  declares (shape x item size) must fit in the member's declared size, so a header claiming
  10^12 elements is refused before any array is allocated;

and turns every fault of a damaged archive (a flipped byte: ``zlib.error``, a bad CRC, a
truncated member) into a :class:`~optcoord.errors.SpecError` naming the file and the array.
"""

from __future__ import annotations

import io
import math
import zipfile
import zlib
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from optcoord import limits
from optcoord.errors import SpecError

__all__ = ["read_npz"]

_DAMAGED = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    NotImplementedError,
    RuntimeError,
)
"""What a damaged archive raises while it is read: bad CRC or directory, a corrupt deflate
stream, a truncated member, an unsupported compression method, and (``RuntimeError``) a member
whose flags say it is encrypted."""


def read_npz(source: bytes | IO[bytes], name: str, limit: str) -> dict[str, NDArray[Any]]:
    """The arrays of an NPZ archive (bytes or a binary file), checked as the module says.

    ``limit`` names the limit that bounds the unpacked size (``record_bytes``).

    Raises
    ------
    SpecError
        Naming the file and, where it is one array's fault, the array.
    """
    bound = int(getattr(limits.current(), limit))
    stream = io.BytesIO(source) if isinstance(source, bytes) else source
    try:
        archive = zipfile.ZipFile(stream)
    except _DAMAGED as exc:
        raise SpecError(name, "", f"not a readable NPZ file ({exc})") from None
    with archive:
        members = archive.infolist()
        total = sum(m.file_size for m in members)
        if total > bound:
            raise SpecError(
                name,
                "",
                f"the archive unpacks to {total} bytes, above the limit {limit} = {bound} "
                f"(raise it with --limit {limit}=VALUE): refused unread",
            )
        arrays: dict[str, NDArray[Any]] = {}
        for member in members:
            key = member.filename.removesuffix(".npy")
            if not member.filename.endswith(".npy") or member.is_dir():
                raise SpecError(name, member.filename, "expected only .npy arrays in the archive")
            if key in arrays:
                raise SpecError(name, key, "the array appears twice in the archive")
            try:
                with archive.open(member) as handle:
                    arrays[key] = _read_member(handle, member.file_size, name, key)
            except SpecError:
                raise
            except _DAMAGED as exc:
                raise SpecError(name, key, f"not a readable array ({exc})") from None
    return arrays


def _read_member(handle: IO[bytes], size: int, name: str, key: str) -> NDArray[Any]:
    fmt = np.lib.format
    version = fmt.read_magic(handle)
    reader = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
    shape, fortran, dtype = reader(handle)
    if dtype.hasobject:
        raise SpecError(name, key, "object arrays (pickles) are refused")
    count = math.prod(shape)
    declared = count * dtype.itemsize
    if declared > size:
        raise SpecError(
            name, key, f"the header declares {declared} bytes, more than the member's {size}"
        )
    data = handle.read(declared + 1)
    if len(data) != declared:
        raise SpecError(name, key, f"expected {declared} bytes of data, found {len(data)}")
    array = np.frombuffer(data, dtype=dtype, count=count)
    if fortran:
        return array.reshape(shape[::-1]).transpose().copy(order="F")
    return array.reshape(shape).copy()
