"""A record of sampled trajectories of a network: the data that learning from data reads.

:class:`Record` holds ``t`` (T,), ``x`` (T, N, n), ``u`` (T, N, m), ``episode`` (T,) and the
leader's states; :func:`from_arrays` validates arrays into one.  The files (NPZ and CSV) are
read and written by :mod:`optcoord.io.records` (docs/records.md).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import SpecError

__all__ = ["ARRAYS", "Record", "from_arrays"]

FloatArray = NDArray[np.float64]

ARRAYS = ("t", "x", "u", "episode", "x0")
"""The arrays of an NPZ record (the last two optional)."""


@dataclass(frozen=True)
class Record:
    """Validated samples of a network (see the module docstring for the meaning of each).

    Attributes
    ----------
    t : (T,) ndarray
    x : (T, N, n) ndarray
    u : (T, N, m) ndarray
    episode : (T,) int64 ndarray
    leader : (T, n) ndarray or None
        ``x0`` of the file.
    source : str
        The file it came from, or ``"<arrays>"``.
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray
    episode: NDArray[np.int64]
    leader: FloatArray | None = None
    source: str = "<arrays>"

    @classmethod
    def from_arrays(
        cls,
        t: ArrayLike,
        x: ArrayLike,
        u: ArrayLike,
        episode: ArrayLike | None = None,
        x0: ArrayLike | None = None,
        *,
        source: str = "<arrays>",
    ) -> Record:
        """A record from arrays, with the checks of the first stage of
        :func:`~optcoord.io.records.read_record`."""
        arrays: dict[str, Any] = {"t": t, "x": x, "u": u}
        if episode is not None:
            arrays["episode"] = episode
        if x0 is not None:
            arrays["x0"] = x0
        return from_arrays({k: np.asarray(v) for k, v in arrays.items()}, source)

    @property
    def n_agents(self) -> int:
        return int(self.x.shape[1])

    def episodes(self) -> list[slice]:
        """The samples of each episode, in order."""
        cut = np.flatnonzero(np.diff(self.episode)) + 1
        edges = [0, *cut.tolist(), self.t.size]
        return [slice(a, b) for a, b in itertools.pairwise(edges)]

    def check_against(
        self, *, n_agents: int, n_states: int, n_inputs: int, leader: bool, min_samples: int = 2
    ) -> None:
        """Refuse a record that does not fit the problem: agents, state and input sizes, the
        leader, and at least ``min_samples`` samples per episode."""
        got = self.x.shape[1:] + self.u.shape[2:]
        want = (n_agents, n_states, n_inputs)
        if got != want:
            names = ("agents", "states per agent", "inputs per agent")
            i = next(i for i in range(3) if got[i] != want[i])
            key = "x" if i < 2 else "u"
            raise SpecError(
                self.source, key, f"the problem has {want[i]} {names[i]}, the record {got[i]}"
            )
        if leader and self.leader is None:
            raise SpecError(
                self.source,
                "x0",
                "the problem has a leader: the record needs its states (x0; in a robot log's "
                'mapping, signals with agent = "leader")',
            )
        for number, part in enumerate(self.episodes()):
            if part.stop - part.start < min_samples:
                raise SpecError(
                    self.source,
                    "episode",
                    f"episode {int(self.episode[part.start])} (the {number + 1}th) has "
                    f"{part.stop - part.start} sample(s); learning needs at least {min_samples}",
                )


def from_arrays(arrays: dict[str, NDArray[Any]], source: str) -> Record:
    """Shapes, finiteness, episodes and times of a record's arrays."""
    for key in ("t", "x", "u"):
        if key not in arrays:
            raise SpecError(source, key, "missing array (a record needs t, x and u)")
    for key, value in arrays.items():
        if np.iscomplexobj(value) or not np.issubdtype(value.dtype, np.number):
            raise SpecError(source, key, f"expected real numbers, got dtype {value.dtype}")
        bad = np.argwhere(~np.isfinite(value))
        if bad.size:
            raise SpecError(source, f"{key}{bad[0].tolist()}", "expected a finite number")
    t, x, u = (arrays[k].astype(np.float64) for k in ("t", "x", "u"))
    if t.ndim != 1 or t.size < 2:
        raise SpecError(source, "t", f"expected (T,) with T >= 2 samples, got shape {t.shape}")
    size = t.size
    if x.ndim != 3 or x.shape[0] != size:
        raise SpecError(source, "x", f"expected shape ({size}, N, n), got {x.shape}")
    if u.ndim != 3 or u.shape[:2] != x.shape[:2]:
        raise SpecError(source, "u", f"expected shape ({size}, {x.shape[1]}, m), got {u.shape}")
    episode = np.zeros(size, dtype=np.int64)
    if "episode" in arrays:
        raw = arrays["episode"]
        if raw.shape != (size,) or not np.all(raw == np.round(raw)):
            raise SpecError(source, "episode", f"expected {size} integers, got shape {raw.shape}")
        episode = raw.astype(np.int64)
    ids = episode[np.r_[True, np.diff(episode) != 0]]
    if np.unique(ids).size != ids.size:
        again = next(int(e) for i, e in enumerate(ids) if e in ids[:i])
        raise SpecError(source, "episode", f"episode {again} is split: give each one contiguous")
    cut = np.flatnonzero(np.diff(episode) == 0)
    back = cut[np.diff(t)[cut] <= 0]
    if back.size:
        i = int(back[0]) + 1
        raise SpecError(
            source,
            f"t[{i}]",
            f"times must increase within an episode: t[{i}] = {t[i]:g} after {t[i - 1]:g}",
        )
    leader = None
    if "x0" in arrays:
        leader = arrays["x0"].astype(np.float64)
        if leader.shape != (size, x.shape[2]):
            raise SpecError(
                source, "x0", f"expected shape ({size}, {x.shape[2]}), got {leader.shape}"
            )
    extra = sorted(set(arrays) - set(ARRAYS))
    if extra:
        raise SpecError(source, extra[0], f"unknown array (a record holds {', '.join(ARRAYS)})")
    return Record(t, x, u, episode, leader, source)
