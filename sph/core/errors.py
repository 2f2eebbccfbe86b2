"""The solver's errors (a module of its own so that every layer can raise them without cycles)."""
from __future__ import annotations

__all__ = ["NonFiniteError"]


class NonFiniteError(FloatingPointError):
    """A quantity became NaN or infinite; attributes particle, quantity, time."""

    def __init__(self, particle: int, quantity: str, time: float, value=None):
        self.particle, self.quantity, self.time = particle, quantity, time
        super().__init__(f"non-finite {quantity} of particle {particle} at t = {time:.6g} s"
                         + (f" (value {value})" if value is not None else ""))
