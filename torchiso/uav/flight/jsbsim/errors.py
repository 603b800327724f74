"""The one error of the JSBSim flights: bad input, an unreadable mission, or a flight that left the
finite or the sky; its message is one line naming the field and the value."""

__all__ = ["FlightError"]


class FlightError(ValueError):
    """Bad input, or a flight that left the finite or the sky; one line naming the value."""
