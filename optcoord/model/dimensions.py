"""The sizes of a model from its named variables: ``n_states`` from its ``state`` names and
``n_inputs`` from its ``inputs`` names, shared by the agents, the leader and the game."""

from __future__ import annotations

__all__ = ["NamedInputs", "NamedState"]


class NamedState:
    """A model whose state is the tuple of names ``state``."""

    state: tuple[str, ...]

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return len(self.state)


class NamedInputs(NamedState):
    """A model with named ``state`` and ``inputs``."""

    inputs: tuple[str, ...]

    @property
    def n_inputs(self) -> int:
        """Input dimension m."""
        return len(self.inputs)
