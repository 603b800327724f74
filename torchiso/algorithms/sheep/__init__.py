"""ISO and SO: the sheep family (paper §2.1-2.2)."""
