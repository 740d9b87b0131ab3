"""Writing results whole or not at all.

Everything a command writes is first staged in a temporary directory beside the destination.
Only when every file is complete is it moved into place: a new destination directory is
renamed into place in one step; into an existing directory each file is moved with
:func:`os.replace` (atomic per file), and nothing else in that directory is touched.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from verify.verdict import to_jsonable

__all__ = ["staged_directory", "write_json"]


@contextmanager
def staged_directory(destination: str | Path) -> Iterator[Path]:
    """Yield a staging directory whose files land in ``destination`` only on success.

    If the block raises, the staging directory is removed and ``destination`` is unchanged.
    """
    dest = Path(destination)
    parent = dest.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=parent))
    umask = os.umask(0)
    os.umask(umask)
    stage.chmod(0o777 & ~umask)  # mkdtemp makes 0700; the result should be an ordinary folder
    try:
        yield stage
        if not dest.exists():
            stage.rename(dest)
            return
        if not dest.is_dir():
            raise NotADirectoryError(f"{dest} exists and is not a directory")
        for item in sorted(stage.rglob("*")):
            target = dest / item.relative_to(stage)
            if item.is_dir():
                target.mkdir(exist_ok=True)
            else:
                os.replace(item, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as strict, indented JSON (numpy values converted)."""
    path.write_text(json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n")
