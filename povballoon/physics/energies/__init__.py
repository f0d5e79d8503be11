"""The terms of the incremental potential of one implicit time step (``physics/step.py``).

Every term is a small object over the system's positions x: (N, 3) float, in
metres (all the moving skins of a scene, one after the other), with

    value(x) -> float         gradient(x) -> (N, 3) float         hessian(x) -> (3N, 3N) sparse

(dof 3*vertex + coordinate) and, for the gas, rank-one parts ``rank_one(x)``
kept out of the sparse matrix (a gas couples every vertex of its skin).  Each is
checked against finite differences of its own value in tests/test_energies.py.

    base.py      Energy, Dissipation (a power P(v) chained to x through the step's
                 velocity map), embedding a body's block in the system
    inertia.py   (c/2) sum m |x - x_hat|^2, the lumped mass matrix
    elastic.py   the membrane's strain energy (physics/membrane.py), slack elements projected
    gas.py       a sealed gas p V^gamma = const; the volume constraint while inflating
    gravity.py   gravity on the lumped masses; buoyancy and the gas's weight by the
                 volume's first moment (hydrostatics, exact on a closed mesh)
    drag.py      quadratic air drag 1/2 rho C_d A |v| v, per face facing the motion
    damping.py   the rubber's viscosity (Kelvin-Voigt), on the rate of strain
    contact.py   the IPC barrier, continuous collision detection and lagged friction (ipctk)
    tether.py    a massless inextensible string as a barrier on its slack
"""

from .base import Dissipation, Energy, Velocity, embed
from .contact import Contact, Obstacle
from .damping import Viscosity
from .drag import Drag
from .elastic import Elastic
from .gas import PrescribedVolume, SealedGas, VolumeConstraint
from .gravity import Gravity, VolumeMoment
from .inertia import Inertia
from .tether import Tether

__all__ = ["Energy", "Dissipation", "Velocity", "embed", "Contact", "Obstacle", "Viscosity", "Drag",
           "Elastic", "PrescribedVolume", "SealedGas", "VolumeConstraint", "Gravity", "VolumeMoment", "Inertia", "Tether"]
