"""Membrane physics (docs/contract.md#membrane-physics): the skin as a thin incompressible hyperelastic
membrane around a prescribed volume of gas.

    laws.py      strain-energy densities (neo-Hookean, Mooney-Rivlin, Gent) and
                 their closed-form sphere curves
    membrane.py  constant-strain triangles: energy, gradient, sparse Hessian; the volume
    ordering.py  nested-dissection ordering for the sparse factorisation
    solver.py    Newton on (x, p) with the volume constraint, continuation in volume;
                 fingers pressed in by active-set contact
    join.py      two balloons joined by a tube: the gas flows from the higher pressure
"""

from .laws import MODELS, Law
from .membrane import Membrane
from .solver import Equilibrium, Finger, SolveError, VolumeSolver

__all__ = ["MODELS", "Law", "Membrane", "Equilibrium", "Finger", "SolveError", "VolumeSolver"]
