"""Exceptions of the pipe network package."""
from __future__ import annotations


class PipeSpecError(ValueError):
    """A pipe network is non-physical or its spec is malformed.

    The message names the key, the segment (``pipe.segment[i]``, 0-based as in the TOML
    array) and the allowed range, so that a command line can print it as it is.
    """
