r"""Closed-form dynamics and kinematics of a planar 3R arm (no Pinocchio).

A serial arm of three links moving in the world x-y plane, each joint
revolute about z; the first joint sits at the world origin. Link :math:`i`
has length :math:`l_i` [m], mass :math:`m_i` [kg], its centre of mass at
distance :math:`c_i` [m] along the link from its joint, and moment of inertia
:math:`I_i` [kg m^2] about z through the centre of mass. Gravity acts along
-z, so it does no work in the plane and the nonlinear effects are the
Coriolis/centrifugal terms alone.

Every formula here is derived by hand and written out term by term. With the
absolute link angles and rates

.. math::

    \phi_1 = q_1,\quad \phi_2 = q_1 + q_2,\quad \phi_3 = q_1 + q_2 + q_3,
    \qquad \omega_i = \dot\phi_i,

and the lumped inertial parameters

.. math::

    p_1 &= I_1 + m_1 c_1^2 + (m_2 + m_3)\, l_1^2, \\
    p_2 &= I_2 + m_2 c_2^2 + m_3 l_2^2, \\
    p_3 &= I_3 + m_3 c_3^2, \\
    a_{12} &= l_1 (m_2 c_2 + m_3 l_2), \quad
    a_{13} = m_3 l_1 c_3, \quad a_{23} = m_3 l_2 c_3,

the kinetic energy is
:math:`T = \tfrac12 \left(p_1\omega_1^2 + p_2\omega_2^2 + p_3\omega_3^2\right)
+ a_{12}\cos q_2\,\omega_1\omega_2 + a_{13}\cos(q_2+q_3)\,\omega_1\omega_3
+ a_{23}\cos q_3\,\omega_2\omega_3`,
from which :class:`Planar3R` takes the mass matrix, the Christoffel symbols
and the Coriolis vector.

This module is the independent side of a two-way check: it must never import
Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from .._validation import as_vector, finite, non_negative, positive
from ..errors import InvalidParameter

#: Joint names of the generated URDF, matching ``urdf/planar_macro_mini.urdf``.
JOINT_NAMES = ("macro_joint", "mini_joint_1", "mini_joint_2")

#: Link names of the generated URDF, matching ``urdf/planar_macro_mini.urdf``.
LINK_NAMES = ("macro_link", "mini_link_1", "mini_link_2")

#: Radius [m] of the rod whose axial inertia m r^2 / 2 the shipped URDF uses
#: for ixx (it does not enter planar motion).
DEFAULT_ROD_RADIUS = 0.01


@dataclass(frozen=True)
class PlanarLink:
    """Inertial and geometric parameters of one link of a planar arm.

    Attributes:
        length: joint-to-joint length along the link's x axis [m], > 0.
        mass: mass [kg], > 0.
        com: distance of the centre of mass along the link from its joint
            [m]; any finite value (it may lie outside the link).
        izz: moment of inertia about z through the centre of mass
            [kg m^2], >= 0.

    Raises:
        InvalidParameter: a value is non-finite, not a number, or out of
            range.
    """

    length: float
    mass: float
    com: float
    izz: float

    def __post_init__(self):
        object.__setattr__(self, "length", positive(self.length, "PlanarLink.length"))
        object.__setattr__(self, "mass", positive(self.mass, "PlanarLink.mass"))
        object.__setattr__(self, "com", finite(self.com, "PlanarLink.com"))
        object.__setattr__(self, "izz", non_negative(self.izz, "PlanarLink.izz"))


def canonical_links() -> tuple[PlanarLink, PlanarLink, PlanarLink]:
    r"""The three links of the canonical arm (``urdf/planar_macro_mini.urdf``).

    Uniform slender rods: :math:`l = (1.0, 0.3, 0.2)` m,
    :math:`m = (20, 2, 1)` kg, centre of mass at mid-length and
    :math:`I_{zz} = m l^2 / 12`.
    """
    rods = ((1.0, 20.0), (0.3, 2.0), (0.2, 1.0))  # (length [m], mass [kg])
    macro, mini_1, mini_2 = (
        PlanarLink(
            length=length, mass=mass, com=length / 2.0, izz=mass * length**2 / 12.0
        )
        for length, mass in rods
    )
    return macro, mini_1, mini_2


class Planar3R:
    r"""Closed-form model of a planar 3R arm (joints about z, base at origin).

    Joint-space dynamics :math:`M(q)\ddot q + C(q,\dot q)\dot q = \tau`
    (no gravity term: gravity is along -z and does no work in the plane).

    Args:
        links: the three links, from the base outwards.

    Attributes:
        links: the three :class:`PlanarLink` s.
        nv: number of joints (3).

    Raises:
        InvalidParameter: ``links`` is not three :class:`PlanarLink` s.
    """

    nv = 3

    def __init__(self, links: Sequence[PlanarLink]):
        links = tuple(links)
        if len(links) != 3 or not all(isinstance(x, PlanarLink) for x in links):
            raise InvalidParameter("links", links, "need exactly three PlanarLink")
        self.links = links
        (l1, m1, c1, i1), (l2, m2, c2, i2), (l3, m3, c3, i3) = (
            (x.length, x.mass, x.com, x.izz) for x in links
        )
        self._lengths = (l1, l2, l3)
        # Lumped parameters of the kinetic energy (module docstring).
        self._p1 = i1 + m1 * c1**2 + (m2 + m3) * l1**2  # [kg m^2]
        self._p2 = i2 + m2 * c2**2 + m3 * l2**2  # [kg m^2]
        self._p3 = i3 + m3 * c3**2  # [kg m^2]
        self._a12 = l1 * (m2 * c2 + m3 * l2)  # [kg m^2]
        self._a13 = m3 * l1 * c3  # [kg m^2]
        self._a23 = m3 * l2 * c3  # [kg m^2]

    # -- dynamics ------------------------------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        r"""Joint-space inertia matrix M(q), (3, 3) [kg m^2].

        .. math::

            M_{11} &= p_1 + p_2 + p_3 + 2a_{12}\cos q_2
                      + 2a_{13}\cos(q_2+q_3) + 2a_{23}\cos q_3, \\
            M_{12} &= p_2 + p_3 + a_{12}\cos q_2 + a_{13}\cos(q_2+q_3)
                      + 2a_{23}\cos q_3, \\
            M_{13} &= p_3 + a_{13}\cos(q_2+q_3) + a_{23}\cos q_3, \\
            M_{22} &= p_2 + p_3 + 2a_{23}\cos q_3, \\
            M_{23} &= p_3 + a_{23}\cos q_3, \qquad M_{33} = p_3,

        and :math:`M_{ji} = M_{ij}`.

        Args:
            q: joint positions, (3,) [rad].
        """
        q = as_vector(q, 3, "q")
        cos2, cos3, cos23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
        p1, p2, p3 = self._p1, self._p2, self._p3
        a12, a13, a23 = self._a12, self._a13, self._a23
        m11 = p1 + p2 + p3 + 2.0 * a12 * cos2 + 2.0 * a13 * cos23 + 2.0 * a23 * cos3
        m12 = p2 + p3 + a12 * cos2 + a13 * cos23 + 2.0 * a23 * cos3
        m13 = p3 + a13 * cos23 + a23 * cos3
        m22 = p2 + p3 + 2.0 * a23 * cos3
        m23 = p3 + a23 * cos3
        m33 = p3
        return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])

    def coriolis_vector(self, q, v) -> np.ndarray:
        r"""Coriolis and centrifugal torques :math:`C(q,\dot q)\dot q`, (3,) [N m].

        With :math:`\sigma_{12} = a_{12}\sin q_2`,
        :math:`\sigma_{13} = a_{13}\sin(q_2+q_3)`,
        :math:`\sigma_{23} = a_{23}\sin q_3` [kg m^2] and
        :math:`\omega_i` the absolute link rates,

        .. math::

            h_1 &= -\sigma_{12}\,(\omega_2^2 - \omega_1^2)
                   - \sigma_{13}\,(\omega_3^2 - \omega_1^2)
                   - \sigma_{23}\,(\omega_3^2 - \omega_2^2), \\
            h_2 &= \sigma_{12}\,\omega_1^2 + \sigma_{13}\,\omega_1^2
                   - \sigma_{23}\,(\omega_3^2 - \omega_2^2), \\
            h_3 &= \sigma_{13}\,\omega_1^2 + \sigma_{23}\,\omega_2^2,

        i.e. in joint rates
        :math:`h_1 = -\sigma_{12}\dot q_2(2\dot q_1+\dot q_2)
        - \sigma_{13}(\dot q_2+\dot q_3)(2\dot q_1+\dot q_2+\dot q_3)
        - \sigma_{23}\dot q_3(2\dot q_1+2\dot q_2+\dot q_3)`.
        Gravity (along -z) adds nothing, so this equals Pinocchio's
        nonlinear effects.

        Args:
            q: joint positions, (3,) [rad].
            v: joint velocities, (3,) [rad/s].
        """
        q, v = as_vector(q, 3, "q"), as_vector(v, 3, "v")
        s12, s13, s23 = self._sines(q)
        w1 = v[0]
        w2 = v[0] + v[1]
        w3 = v[0] + v[1] + v[2]
        # w_j^2 - w_i^2 = (w_j - w_i)(w_j + w_i): the relative rate of the two
        # links times the sum of their rates.
        h1 = (
            -s12 * v[1] * (w2 + w1)
            - s13 * (v[1] + v[2]) * (w3 + w1)
            - s23 * v[2] * (w3 + w2)
        )
        h2 = s12 * w1**2 + s13 * w1**2 - s23 * v[2] * (w3 + w2)
        h3 = s13 * w1**2 + s23 * w2**2
        return np.array([h1, h2, h3])

    def coriolis_matrix(self, q, v) -> np.ndarray:
        r"""Coriolis matrix of Christoffel symbols, (3, 3) [kg m^2/s].

        :math:`C_{ij} = \sum_k \Gamma_{ijk}\dot q_k` with
        :math:`\Gamma_{ijk} = \tfrac12(\partial_k M_{ij} + \partial_j M_{ik}
        - \partial_i M_{jk})`, so that :math:`C\dot q` is
        :meth:`coriolis_vector` and :math:`\dot M - 2C` is skew-symmetric.
        With :math:`\sigma` as in :meth:`coriolis_vector`,

        .. math::

            C = \begin{bmatrix}
              -(\sigma_{12}+\sigma_{13})\dot q_2 - (\sigma_{13}+\sigma_{23})\dot q_3
              & -(\sigma_{12}+\sigma_{13})(\dot q_1+\dot q_2)
                - (\sigma_{13}+\sigma_{23})\dot q_3
              & -(\sigma_{13}+\sigma_{23})(\dot q_1+\dot q_2+\dot q_3) \\
              (\sigma_{12}+\sigma_{13})\dot q_1 - \sigma_{23}\dot q_3
              & -\sigma_{23}\dot q_3
              & -\sigma_{23}(\dot q_1+\dot q_2+\dot q_3) \\
              (\sigma_{13}+\sigma_{23})\dot q_1 + \sigma_{23}\dot q_2
              & \sigma_{23}(\dot q_1+\dot q_2)
              & 0
            \end{bmatrix}.

        Args:
            q: joint positions, (3,) [rad].
            v: joint velocities, (3,) [rad/s].
        """
        q, v = as_vector(q, 3, "q"), as_vector(v, 3, "v")
        s12, s13, s23 = self._sines(q)
        v1, v2, v3 = v
        return np.array(
            [
                [
                    -(s12 + s13) * v2 - (s13 + s23) * v3,
                    -(s12 + s13) * (v1 + v2) - (s13 + s23) * v3,
                    -(s13 + s23) * (v1 + v2 + v3),
                ],
                [
                    (s12 + s13) * v1 - s23 * v3,
                    -s23 * v3,
                    -s23 * (v1 + v2 + v3),
                ],
                [
                    (s13 + s23) * v1 + s23 * v2,
                    s23 * (v1 + v2),
                    0.0,
                ],
            ]
        )

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        r"""Joint accelerations, (3,) [rad/s^2].

        .. math::

            \ddot q = M(q)^{-1}\left(\tau - C(q,\dot q)\dot q\right).

        Args:
            q: joint positions, (3,) [rad].
            v: joint velocities, (3,) [rad/s].
            tau: joint torques, (3,) [N m].
        """
        tau = as_vector(tau, 3, "tau")
        return np.linalg.solve(self.mass_matrix(q), tau - self.coriolis_vector(q, v))

    # -- kinematics ----------------------------------------------------------

    def end_point(self, q) -> np.ndarray:
        r"""World x, y of the tip of link 3, (2,) [m].

        .. math::

            x = \sum_{i=1}^3 l_i\cos\phi_i, \qquad y = \sum_{i=1}^3 l_i\sin\phi_i.

        Args:
            q: joint positions, (3,) [rad].
        """
        q = as_vector(q, 3, "q")
        l1, l2, l3 = self._lengths
        phi1, phi2, phi3 = np.cumsum(q)
        return np.array(
            [
                l1 * math.cos(phi1) + l2 * math.cos(phi2) + l3 * math.cos(phi3),
                l1 * math.sin(phi1) + l2 * math.sin(phi2) + l3 * math.sin(phi3),
            ]
        )

    def jacobian(self, q) -> np.ndarray:
        r"""Jacobian of :meth:`end_point`, (2, 3) [m/rad].

        Column :math:`j` is the tip's velocity per unit rate of joint
        :math:`j`, which turns every link from :math:`j` outwards:

        .. math::

            J_{:,j} = \sum_{i \ge j} l_i
                \begin{bmatrix} -\sin\phi_i \\ \cos\phi_i \end{bmatrix}.

        Args:
            q: joint positions, (3,) [rad].
        """
        q = as_vector(q, 3, "q")
        l1, l2, l3 = self._lengths
        phi1, phi2, phi3 = np.cumsum(q)
        x1, x2, x3 = l1 * math.cos(phi1), l2 * math.cos(phi2), l3 * math.cos(phi3)
        y1, y2, y3 = l1 * math.sin(phi1), l2 * math.sin(phi2), l3 * math.sin(phi3)
        return np.array(
            [
                [-(y1 + y2 + y3), -(y2 + y3), -y3],
                [x1 + x2 + x3, x2 + x3, x3],
            ]
        )

    def jacobian_dot_times_v(self, q, v) -> np.ndarray:
        r"""Velocity-product tip acceleration :math:`\dot J\dot q`, (2,) [m/s^2].

        The tip's acceleration when :math:`\ddot q = 0`: the centripetal
        accelerations of the link vectors:

        .. math::

            \dot J\dot q = -\sum_{i=1}^3 l_i\,\omega_i^2
                \begin{bmatrix} \cos\phi_i \\ \sin\phi_i \end{bmatrix}.

        Args:
            q: joint positions, (3,) [rad].
            v: joint velocities, (3,) [rad/s].
        """
        q, v = as_vector(q, 3, "q"), as_vector(v, 3, "v")
        l1, l2, l3 = self._lengths
        phi1, phi2, phi3 = np.cumsum(q)
        w1, w2, w3 = np.cumsum(v)
        return np.array(
            [
                -(
                    l1 * w1**2 * math.cos(phi1)
                    + l2 * w2**2 * math.cos(phi2)
                    + l3 * w3**2 * math.cos(phi3)
                ),
                -(
                    l1 * w1**2 * math.sin(phi1)
                    + l2 * w2**2 * math.sin(phi2)
                    + l3 * w3**2 * math.sin(phi3)
                ),
            ]
        )

    # -- helpers -------------------------------------------------------------

    def _sines(self, q: np.ndarray) -> tuple[float, float, float]:
        """The sigma terms of :meth:`coriolis_vector` [kg m^2]."""
        return (
            self._a12 * math.sin(q[1]),
            self._a13 * math.sin(q[1] + q[2]),
            self._a23 * math.sin(q[2]),
        )

    def __repr__(self) -> str:
        return f"Planar3R(links={list(self.links)!r})"


def planar_3r_urdf(
    links: Sequence[PlanarLink],
    *,
    name: str = "planar_3r",
    ixx: float | Sequence[float] | None = None,
) -> str:
    """URDF text of a planar 3R arm with the canonical arm's structure.

    Same tree and names as ``urdf/planar_macro_mini.urdf``: ``base_link``,
    then joints ``macro_joint``, ``mini_joint_1``, ``mini_joint_2`` (revolute
    about z, limits +-pi rad, each at the tip of the previous link), and a
    fixed frame ``end_effector`` at the tip of link 3. Each link's inertial
    puts the centre of mass at ``(com, 0, 0)`` with ``iyy = izz`` (a rod
    along x). No visuals; effort and velocity limits are placeholders
    (2000 N m, 20 rad/s) that the dynamics never read. Floats are written
    with :func:`repr` so that a parser reads back exactly the same numbers.

    Args:
        links: the three links, from the base outwards.
        name: robot name.
        ixx: inertia about the link's own axis [kg m^2], one value or one per
            link, each > 0; it does not enter planar motion. Default: that
            of a solid rod of radius 0.01 m, ``m r^2 / 2``, as in the shipped
            URDF.

    Returns:
        The URDF document.

    Raises:
        InvalidParameter: ``links`` is not three :class:`PlanarLink` s, or
            ``ixx`` is not positive.
        ShapeMismatch: ``ixx`` is a sequence whose length is not 3.
    """
    links = Planar3R(links).links
    if ixx is None:
        axial = [x.mass * DEFAULT_ROD_RADIUS**2 / 2.0 for x in links]
    elif np.ndim(ixx) == 0:
        axial = [positive(ixx, "ixx")] * 3
    else:
        values = as_vector(ixx, 3, "ixx")
        axial = [positive(value, f"ixx[{i}]") for i, value in enumerate(values)]
    pi = repr(math.pi)
    parents = ("base_link", *LINK_NAMES[:2])
    offsets = (0.0, links[0].length, links[1].length)
    parts = [
        f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n'
        '  <link name="base_link"/>\n'
    ]
    for joint, parent, child, offset, link, axial_inertia in zip(
        JOINT_NAMES, parents, LINK_NAMES, offsets, links, axial, strict=True
    ):
        parts.append(
            f'  <joint name="{joint}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n'
            f'    <origin xyz="{offset!r} 0 0" rpy="0 0 0"/>\n'
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="-{pi}" upper="{pi}" effort="2000" velocity="20"/>\n'
            "  </joint>\n"
            f'  <link name="{child}">\n'
            "    <inertial>\n"
            f'      <origin xyz="{link.com!r} 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{link.mass!r}"/>\n'
            f'      <inertia ixx="{axial_inertia!r}" ixy="0" ixz="0" '
            f'iyy="{link.izz!r}" iyz="0" izz="{link.izz!r}"/>\n'
            "    </inertial>\n"
            "  </link>\n"
        )
    parts.append(
        '  <joint name="end_effector_joint" type="fixed">\n'
        f'    <parent link="{LINK_NAMES[2]}"/>\n'
        '    <child link="end_effector"/>\n'
        f'    <origin xyz="{links[2].length!r} 0 0" rpy="0 0 0"/>\n'
        "  </joint>\n"
        '  <link name="end_effector"/>\n'
        "</robot>\n"
    )
    return "".join(parts)
