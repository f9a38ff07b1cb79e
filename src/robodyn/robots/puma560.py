"""The Unimation PUMA 560 with the Corke & Armstrong-Hélouvry parameters, as a Pinocchio model.

Units: SI and radians. Lengths m, masses kg, inertias kg·m², motor inertia at the motor
kg·m², viscous friction at the motor N·m·s/rad, Coulomb friction at the motor N·m,
gravity m/s².

Source of the numbers: P. Corke and B. Armstrong-Hélouvry, "A search for consensus among
model parameters reported for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608–1613,
as tabulated in the Robotics Toolbox for Python 1.5, ``roboticstoolbox.models.DH.Puma560``
(standard DH, pedestal included so that d1 = 26.45 in; m1 = 0 because Armstrong found no
value and it does not enter the dynamics). They are copied here so that the toolbox is only
a test-time oracle; ``tests/test_robots.py`` compares against it.

Kinematics use standard Denavit–Hartenberg parameters: the transform from link frame i-1
to link frame i is ``Rz(q_i) · Tz(d_i) · Tx(a_i) · Rx(alpha_i)``. In the Pinocchio model joint
i's frame is DH frame i-1 (joint i rotates it about its z axis), link i's inertia (given in
DH frame i) is placed by ``A_i = Tz(d_i) · Tx(a_i) · Rx(alpha_i)``, and joint i+1 sits at the
same ``A_i``.

Drive model (as in the toolbox): motor inertia ``Jm`` and gear ratio ``G`` add ``Jm G²`` to
the diagonal of M; friction adds ``F = B G² qd + |G| Tc`` to the joint torque, with
``Tc = Tc+`` for ``qd > 0``, ``Tc-`` for ``qd < 0`` and 0 at rest (no stiction).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi

import numpy as np
import pinocchio as pin

from .pinocchio_robot import PinocchioRobot

__all__ = ["DHLink", "PUMA560_LINKS", "Puma560", "dh_model", "puma560"]


@dataclass(frozen=True)
class DHLink:
    """One standard-DH revolute link with its mass properties and drive.

    Attributes
    ----------
    d, a : float
        DH link offset and link length, m.
    alpha : float
        DH link twist, rad.
    m : float
        Link mass, kg.
    r : tuple of 3 floats
        Centre of mass in link frame i, m.
    I : tuple of 6 floats
        Inertia about the centre of mass in link frame i,
        ``(Ixx, Iyy, Izz, Ixy, Iyz, Ixz)``, kg·m².
    Jm : float
        Motor rotor inertia, at the motor, kg·m².
    G : float
        Gear ratio, motor angle / joint angle (its sign only says the motor turns the other way).
    B : float
        Motor viscous friction, at the motor, N·m·s/rad.
    Tc : tuple of 2 floats
        Motor Coulomb friction for positive and negative velocity, at the motor, N·m.
    qlim : tuple of 2 floats
        Joint limits, rad.
    """

    d: float
    a: float
    alpha: float
    m: float
    r: tuple[float, float, float]
    I: tuple[float, float, float, float, float, float]  # noqa: E741 (the field's name)
    Jm: float
    G: float
    B: float
    Tc: tuple[float, float]
    qlim: tuple[float, float]

    @property
    def inertia_matrix(self) -> np.ndarray:
        """Inertia tensor about the centre of mass in link frame i, (3, 3), kg·m²."""
        Ixx, Iyy, Izz, Ixy, Iyz, Ixz = self.I
        return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])


_DEG = pi / 180
_INCH = 0.0254

#: PUMA 560, Corke & Armstrong-Hélouvry (1994) via RTB-Python 1.5 ``models.DH.Puma560``,
#: one row per link (columns as in :class:`DHLink`):
#:
#: ==  ========  ======  =====  =====  =====================  ======================  ======  ========  ========  =================
#: i   d (m)     a (m)   alpha  m(kg)  r (m)                  Ixx, Iyy, Izz (kg·m²)   Jm      G         B         Tc+, Tc- (N·m)
#: ==  ========  ======  =====  =====  =====================  ======================  ======  ========  ========  =================
#: 1   26.45 in  0       π/2    0      0, 0, 0                0, .35, 0               200e-6  -62.6111  1.48e-3   .395, -.435
#: 2   0         .4318   0      17.4   -.3638, .006, .2275    .13, .524, .539         200e-6  107.815   .817e-3   .126, -.071
#: 3   .15005    .0203   -π/2   4.8    -.0203, -.0141, .070   .066, .086, .0125       200e-6  -53.7063  1.38e-3   .132, -.105
#: 4   .4318     0       π/2    .82    0, .019, 0             1.8e-3, 1.3e-3, 1.8e-3  33e-6   76.0364   71.2e-6   11.2e-3, -16.9e-3
#: 5   0         0       -π/2   .34    0, 0, 0                .3e-3, .4e-3, .3e-3     33e-6   71.923    82.6e-6   9.26e-3, -14.5e-3
#: 6   0         0       0      .09    0, 0, .032             .15e-3, .15e-3, .04e-3  33e-6   76.686    36.7e-6   3.96e-3, -10.5e-3
#: ==  ========  ======  =====  =====  =====================  ======================  ======  ========  ========  =================
#:
#: Products of inertia are zero. Joint limits (deg): ±160, -45…225, -225…45, -110…170,
#: ±100, ±266.
PUMA560_LINKS: tuple[DHLink, ...] = (
    DHLink(d=26.45 * _INCH, a=0.0, alpha=pi / 2, m=0.0, r=(0.0, 0.0, 0.0),
           I=(0.0, 0.35, 0.0, 0.0, 0.0, 0.0), Jm=200e-6, G=-62.6111, B=1.48e-3,
           Tc=(0.395, -0.435), qlim=(-160 * _DEG, 160 * _DEG)),
    DHLink(d=0.0, a=0.4318, alpha=0.0, m=17.4, r=(-0.3638, 0.006, 0.2275),
           I=(0.13, 0.524, 0.539, 0.0, 0.0, 0.0), Jm=200e-6, G=107.815, B=0.817e-3,
           Tc=(0.126, -0.071), qlim=(-45 * _DEG, 225 * _DEG)),
    DHLink(d=0.15005, a=0.0203, alpha=-pi / 2, m=4.8, r=(-0.0203, -0.0141, 0.070),
           I=(0.066, 0.086, 0.0125, 0.0, 0.0, 0.0), Jm=200e-6, G=-53.7063, B=1.38e-3,
           Tc=(0.132, -0.105), qlim=(-225 * _DEG, 45 * _DEG)),
    DHLink(d=0.4318, a=0.0, alpha=pi / 2, m=0.82, r=(0.0, 0.019, 0.0),
           I=(1.8e-3, 1.3e-3, 1.8e-3, 0.0, 0.0, 0.0), Jm=33e-6, G=76.0364, B=71.2e-6,
           Tc=(11.2e-3, -16.9e-3), qlim=(-110 * _DEG, 170 * _DEG)),
    DHLink(d=0.0, a=0.0, alpha=-pi / 2, m=0.34, r=(0.0, 0.0, 0.0),
           I=(0.3e-3, 0.4e-3, 0.3e-3, 0.0, 0.0, 0.0), Jm=33e-6, G=71.923, B=82.6e-6,
           Tc=(9.26e-3, -14.5e-3), qlim=(-100 * _DEG, 100 * _DEG)),
    DHLink(d=0.0, a=0.0, alpha=0.0, m=0.09, r=(0.0, 0.0, 0.032),
           I=(0.15e-3, 0.15e-3, 0.04e-3, 0.0, 0.0, 0.0), Jm=33e-6, G=76.686, B=36.7e-6,
           Tc=(3.96e-3, -10.5e-3), qlim=(-266 * _DEG, 266 * _DEG)),
)  # fmt: skip


def dh_model(links: tuple[DHLink, ...] | list[DHLink], name: str = "dh_robot") -> pin.Model:
    """Build a fixed-base Pinocchio model of a serial revolute arm from standard DH links.

    Parameters
    ----------
    links : sequence of DHLink
        Links 1…n, base first.
    name : str
        Model name.

    Returns
    -------
    model : pinocchio.Model
        n revolute-z joints; joint i's frame is DH frame i-1, and link i's inertia is
        expressed in it through ``A_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``. Armature is zero.
    """
    model = pin.Model()
    model.name = name
    parent = 0  # the universe (base frame)
    placement = pin.SE3.Identity()
    frame = 0
    for i, link in enumerate(links, start=1):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        model.lowerPositionLimit[jid - 1] = link.qlim[0]
        model.upperPositionLimit[jid - 1] = link.qlim[1]
        c, s = np.cos(link.alpha), np.sin(link.alpha)
        A = pin.SE3(
            np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]),
            np.array([link.a, 0.0, link.d]),
        )
        body = pin.Inertia(link.m, np.array(link.r, dtype=float), link.inertia_matrix)
        model.appendBodyToJoint(jid, body, A)
        frame = model.addJointFrame(jid, frame)
        frame = model.addBodyFrame(f"link{i}", jid, A, frame)
        parent, placement = jid, A
    return model


class Puma560(PinocchioRobot):
    """The PUMA 560 plant; build it with :func:`puma560`."""

    links: tuple[DHLink, ...] = PUMA560_LINKS


def puma560(*, motor_inertia: bool = True, friction: bool = False, gravity: float = 9.81) -> Puma560:
    """The Corke & Armstrong-Hélouvry PUMA 560 (6 revolute joints).

    Parameters
    ----------
    motor_inertia : bool
        Add the reflected motor inertia ``Jm G²`` to the diagonal of M (as the Robotics
        Toolbox does; M[0, 0] at q = 0 is then 3.96 kg·m² instead of 3.18).
    friction : bool
        Include joint friction ``F = B G² qd + |G| Tc±`` (the torque it adds), the
        negative of the toolbox's ``Puma560().friction(qd)`` (the torque friction exerts).
    gravity : float
        Magnitude of gravity along -z of the base, m/s².

    Returns
    -------
    robot : Puma560
        ``robot.describe()`` is ``{"name": "puma560", "motor_inertia": ...,
        "friction": ..., "gravity": ...}``.
    """
    links = PUMA560_LINKS
    Jm = np.array([link.Jm for link in links])
    G = np.array([link.G for link in links])
    B = np.array([link.B for link in links])
    Tc = np.array([link.Tc for link in links])
    kwargs = {}
    if friction:  # referred to the joint: viscous scales with G², Coulomb with |G|
        kwargs = dict(
            viscous=B * G**2, coulomb_pos=np.abs(G) * Tc[:, 0], coulomb_neg=np.abs(G) * Tc[:, 1]
        )
    return Puma560(
        dh_model(links, "puma560"),
        name="puma560",
        armature=Jm * G**2 if motor_inertia else None,
        gravity=gravity,
        settings={
            "motor_inertia": bool(motor_inertia),
            "friction": bool(friction),
            "gravity": float(gravity),
        },
        **kwargs,
    )
