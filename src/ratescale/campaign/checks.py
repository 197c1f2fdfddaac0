"""Checks of a campaign file's parsed TOML tables, shared by the ``[campaign]`` table
(:mod:`ratescale.campaign.spec`) and the ``[slurm]`` table (:mod:`ratescale.campaign.slurm`).

Each raises :class:`~ratescale.errors.InputError` naming the table or key at fault.
"""

from __future__ import annotations

from typing import Any, Mapping

from ratescale.errors import InputError


def positive_int(value: Any, where: str, minimum: int = 1) -> int:
    """``value`` when it is an integer (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"{where} = {value!r} must be an integer >= {minimum}")
    return value


def check_keys(table: Mapping, allowed: tuple[str, ...], where: str) -> None:
    """Refuse a key of ``table`` (the TOML table ``[where]``) that is not in ``allowed``."""
    for key in table:
        if key not in allowed:
            raise InputError(
                f"unknown key {key!r} in table [{where}]; allowed: {', '.join(allowed)}")
