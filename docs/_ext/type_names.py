"""Sphinx extension: numpy's ``ArrayLike`` by its name in signatures, linked to numpy's page.

autodoc evaluates ``x: ArrayLike`` into the Union numpy defines it as (``_Buffer |
_SupportsArray[dtype[Any]] | ... | _NestedSequence[complex | bytes | str]``), which is long
and names private classes.  The signatures get the name back, and a reference to it (a
``py:class`` role) is resolved as the ``py:data`` numpy's inventory lists it under.
"""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike
from sphinx.util.typing import stringify_annotation

_EXPANDED = tuple(
    stringify_annotation(ArrayLike, mode)
    for mode in ("fully-qualified-except-typing", "fully-qualified", "smart")
)
_NAME = "ArrayLike"


def _signature(
    app: Any, what: str, name: str, obj: Any, options: Any, signature: str | None, ret: str | None
) -> tuple[str | None, str | None]:
    def short(text: str | None) -> str | None:
        if text is None:
            return None
        for expanded in _EXPANDED:
            text = text.replace(expanded, _NAME)
        return text

    return short(signature), short(ret)


def _missing(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    if node.get("refdomain") != "py" or node.get("reftarget") not in (
        _NAME,
        "numpy.typing.ArrayLike",
    ):
        return None
    from sphinx.ext import intersphinx

    node["reftarget"], node["reftype"] = "numpy.typing.ArrayLike", "data"
    return intersphinx.missing_reference(app, env, node, contnode)


def setup(app: Any) -> dict[str, Any]:
    app.connect("autodoc-process-signature", _signature)
    app.connect("missing-reference", _missing, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
