"""One process's rigs for a :class:`~feedrig.rigset.RigSpec`: the plain :class:`RigSet`, or
the commissioning objective's rigs when the spec carries one. Above :mod:`feedrig.rigset` and
:mod:`feedrig.commissioning`; below :mod:`feedrig.tuning` (its worker processes and local rigs)
and :mod:`feedrig.distributed` (a Dask worker's rigs), which both open rigs this way."""

from __future__ import annotations

from typing import Any

from feedrig.rigset import RigSet, RigSpec

__all__ = ["make_rigset"]


def make_rigset(spec: RigSpec) -> Any:
    """The rigs of one process for the spec's objective."""
    if spec.commissioning is None:
        return RigSet(spec)
    from feedrig.commissioning import CommissioningRigSet

    return CommissioningRigSet(spec)
