"""The core's exceptions raised from Python with the attributes they carry
when the core raises them: ``field``, ``fields``, ``value``, ``allowed`` and
``path`` (None where they do not apply)."""

from __future__ import annotations

from typing import Any

from . import _core


def invalid_input(message: str, *, field: str, value: Any = None, allowed: str | None = None) -> _core.InvalidInputError:
    """``InvalidInputError`` (a ``ValueError``) naming `field`, its `value` and what is `allowed`."""
    error = _core.InvalidInputError(message)
    error.field, error.fields, error.value, error.allowed = field, (field,), value, allowed
    return error
