"""The load: which bodies the grips hold, the motion they impose, and the initial velocity
(spec §5, §8.E.4).

At t = 0 every nucleus moves with v1 = ε̇·x1 (``SolverOptions.initial_velocity="strain_rate"``;
``"rest"``: at rest but for the grips). The bodies whose cell touches the face x1 = 0
(``SolverOptions.grip_bodies="cells"``, default; ``"nuclei"``: those whose nucleus lies on it,
``meso.on_face["x1_min"]``) keep u1 = 0 and those on x1 = D move with u1 = ε̇·D·t; their
rotations are held (``grip="clamped"``, default), also u2, u3 (``"fixed"``) or nothing else
(``"free"``); every other DOF is free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratescale.discrete.options import SolverOptions
from ratescale.errors import InputError
from ratescale.meso.structure import Mesostructure


def gripped_bodies(meso: Mesostructure, bodies: str = "nuclei") -> tuple[np.ndarray, np.ndarray]:
    """The bodies the grips hold on the faces x1 = 0 and x1 = D (sorted body indices).

    ``"nuclei"``: those whose nucleus lies on the face (``meso.on_face``, spec §5); ``"cells"``:
    those whose cell touches the face (``meso.boundaries``), the on-face nuclei included, i.e.
    what a rigid plate on the face holds (see ``SolverOptions.grip_bodies``).
    """
    if bodies == "nuclei":
        source, what = meso.on_face, "no nuclei on the faces x1 = 0 and x1 = D (on_face)"
    elif bodies == "cells":
        source, what = meso.boundaries, "no cells touching the faces x1 = 0 and x1 = D"
    else:
        raise InputError(f"grip bodies {bodies!r}; allowed: nuclei, cells")
    lo = np.asarray(source.get("x1_min", []), dtype=np.int64)
    hi = np.asarray(source.get("x1_max", []), dtype=np.int64)
    if lo.size == 0 or hi.size == 0:
        hint = (" (a face without nuclei needs grip_bodies='cells')"
                if bodies == "nuclei" else "")
        raise InputError(f"the mesostructure has {what}; the load cannot be applied{hint}")
    return lo, hi


def _prescribed(lo: np.ndarray, hi: np.ndarray, D: float, strain_rate: float,
                grip: str) -> tuple[np.ndarray, np.ndarray]:
    """Prescribed DOFs and their velocities for the gripped bodies ``lo`` (x1 = 0) and ``hi``
    (x1 = D): u1 of ``lo``, u1 of ``hi``, then the held components body by body."""
    dofs = [6 * lo, 6 * hi]
    vel = [np.zeros(lo.size), np.full(hi.size, strain_rate * D)]
    held = {"free": (), "clamped": (3, 4, 5), "fixed": (3, 4, 5, 1, 2)}.get(grip)
    if held is None:
        raise InputError(f"grip {grip!r}; allowed: clamped, free, fixed")
    if held:  # body by body: θ1, θ2, θ3 (and u2, u3 for "fixed") of each gripped body
        gripped = np.concatenate([lo, hi])
        extra = (6 * gripped[:, None] + np.asarray(held)[None, :]).ravel()
        dofs.append(extra)
        vel.append(np.zeros(extra.size))
    return np.concatenate(dofs), np.concatenate(vel)


def loading(meso: Mesostructure, strain_rate: float, grip: str = "clamped",
            bodies: str = "nuclei") -> tuple[np.ndarray, np.ndarray]:
    """Prescribed DOFs and their velocities [m/s].

    The gripped bodies are :func:`gripped_bodies` (``bodies``). The first ``len(lo)`` entries
    are u1 of the x1 = 0 bodies, the next ``len(hi)`` u1 of the x1 = D bodies; with
    ``grip="clamped"`` the rotations θ1, θ2, θ3 of both sets follow body by body, held at zero,
    and with ``grip="fixed"`` θ1, θ2, θ3, u2, u3 of each (see ``SolverOptions.grip``).
    """
    lo, hi = gripped_bodies(meso, bodies)
    return _prescribed(lo, hi, float(meso.size[0]), strain_rate, grip)


@dataclass(frozen=True)
class Grips:
    """The grips of one run: the gripped bodies, the prescribed DOFs and their velocities.

    Attributes
    ----------
    lo, hi : (k,) int
        Bodies held at x1 = 0 and moved at x1 = D (:func:`gripped_bodies`).
    dofs, velocity : (p,) int, (p,) float
        Prescribed DOFs and velocities (:func:`loading`'s order: u1 of ``lo``, u1 of ``hi``,
        then the held components).
    """

    lo: np.ndarray
    hi: np.ndarray
    dofs: np.ndarray
    velocity: np.ndarray

    @classmethod
    def build(cls, meso: Mesostructure, strain_rate: float, options: SolverOptions) -> "Grips":
        lo, hi = gripped_bodies(meso, options.grip_bodies)
        dofs, velocity = _prescribed(lo, hi, float(meso.size[0]), strain_rate, options.grip)
        return cls(lo, hi, dofs, velocity)

    @property
    def pulled(self) -> np.ndarray:
        """The u1 DOFs of the x1 = D bodies (their mean over D is the applied strain ε_a)."""
        return self.dofs[self.lo.size:self.lo.size + self.hi.size]

    def reaction_stresses(self, reaction: np.ndarray, area: float) -> tuple[float, float]:
        """The x1 reaction stresses of the x1 = 0 and x1 = D faces [Pa] from the reactions of
        the prescribed DOFs (:meth:`Network.reaction`), over the face area."""
        n_lo = self.lo.size
        return (-float(np.sum(reaction[:n_lo])) / area,
                float(np.sum(reaction[n_lo:n_lo + self.hi.size])) / area)


def initial_velocity(meso: Mesostructure, strain_rate: float,
                     options: SolverOptions) -> np.ndarray:
    """v(0) (6n,): v1 = ε̇·x1 on every nucleus (``initial_velocity="strain_rate"``, spec §5) or
    zero (``"rest"``); the grips' own velocities are set on top (:meth:`Network.initial_state`)."""
    v0 = np.zeros(6 * meso.n_bodies)
    if options.initial_velocity == "strain_rate":
        v0[0::6] = strain_rate * meso.nuclei[:, 0]
    return v0
