"""Exception family of the components (no FMI here)."""

from __future__ import annotations


class ComponentError(Exception):
    """Base of every error raised by :mod:`components`."""


class ParameterError(ComponentError, ValueError):
    """A parameter is non-physical or non-finite; the message names it and its value."""


class InputError(ComponentError, ValueError):
    """An input signal is malformed or non-finite; the message names the input."""
