"""Flight logs in, one normalised FlightLog out (see model.py for the conventions)."""

from .model import FlightLog

__all__ = ["FlightLog"]
