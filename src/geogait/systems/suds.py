"""The shape-underactuated dissipative systems (SUDS) of thesis §4.1.5, as geogait systems and plants.

Four examples, each a :class:`~geogait.systems.plants.PassiveJointPlant` (the
passive joints obey ``M_pu rdot_u + (M_pp + D) rdot_p = -K (r_p - rest)``,
eqs. 4.8-4.14) around a :class:`~geogait.systems.base.StokesianSystem`:

* :class:`LinearPassiveSwimmer` (§4.1.5.1), on the line (group ``R1``);
* :class:`PushmepullyouSwimmer` (§4.1.5.2), on the line;
* the 3-link and 9-link Purcell swimmers with passive torsional springs (§4.1.5.3), on SE(2).

:data:`SUDS_SYSTEMS` maps a name to a factory returning a :class:`SudsCase`
(the plant, the thesis's drive ``r_u(t)`` as a gait of phase ``phi = t``, the
group, a description). The thesis writes its drives as functions of time
``t``; with the driver's default period ``2 pi`` (one radian of phase per time
unit) the phase is ``t``, so run the cases with that period: the passive
dynamics are *not* rate independent at fixed spring constants (a spring
relaxes in fixed time), so another period is another experiment.

Both 1-D systems use linear resistive drag (force ``-mu v`` on a body of drag
coefficient ``mu`` moving at ``v``; for a slender bar, ``c`` per unit length
along its axis and ``drag_ratio * c`` across it), zero net force on the
swimmer, and the power ``P = sum mu v^2`` (integrated along deforming bars).
With ``xi = A(r) rdot`` from the force balance, ``P = rdot^T M(r) rdot`` gives
the metric, and the generalized fluid force on the joints is ``-M rdot``
(the envelope argument: ``dP/dxi = 0`` at the balance, so the reduced
quadratic form gives the joint forces). Shapes are ordered ``(r_u, r_p)``:
actuated coordinate first, passive second (the thesis numbers them the other
way round for the linear swimmer and the pushmepullyou; see below).

Linear passive swimmer (§4.1.5.1)
---------------------------------
Geometry (all on the x axis, our reading of the text). A payload of drag
``c l`` sits at ``x`` (the body frame; ``g = x``). A spring-damper of length
``s = r_p`` (thesis ``r_1``; rest length ``l_k``, constant ``k``, damping
``d``) joins it to the junction of a T-shaped paddle at ``x + s``. The paddle
has a crossbar across the axis, of height ``L - a``, centred on the junction,
and a stem along the axis, of length ``a = r_u`` (thesis ``r_2``), from the
junction away from the payload. Total bar length ``L`` is conserved: changing
``a`` moves length from the crossbar into the stem. Each bar deforms uniformly
about the junction: the stem's material at distance ``sigma`` from the
junction moves at ``v_J + (sigma / a) adot`` along x (``v_J = xdot + sdot``),
the crossbar translates at ``v_J`` along x and stretches symmetrically along
y at ``(eta / h) hdot`` (``h = L - a``, ``hdot = -adot``).

Forces along x (resistive force theory):

* payload:  ``-c l xdot``;
* crossbar (broadside): ``-rho c (L - a) v_J``, ``rho = drag_ratio``;
* stem (axial): ``-int_0^a c (v_J + sigma adot / a) dsigma = -c a (v_J + adot / 2)``;
* the crossbar's stretching along y gives no net force (symmetric).

Zero net force, with ``mu_p(a) = c (rho (L - a) + a)`` the paddle's drag::

    c l xdot + mu_p (xdot + sdot) + (c a / 2) adot = 0
    =>  A = -[c a / 2, mu_p] / (c l + mu_p)          (columns: adot, sdot).

The passive joint: the spring-damper tension ``T = k (s - l_k) + d sdot``
pulls payload and paddle together; the payload's balance is
``c l xdot = k (s - l_k) + d sdot`` (the paddle's is the same by the net-force
balance). The power is::

    P = c l xdot^2 + rho c (L - a) v_J^2 + c a (v_J^2 + v_J adot + adot^2 / 3)
        + c (L - a) adot^2 / 12,

and ``M = c l A^T A + mu_p J^T J + (c a / 2)(J^T e_u + e_u^T J)
+ c (a / 3 + (L - a) / 12) e_u^T e_u`` with ``J = A + e_p`` (``e_u``, ``e_p``
the unit rows). One checks ``(M rdot)_p = -c l xdot``, so the plant's passive
rows ``M_pu adot + (M_pp + d) sdot = -k (s - l_k)`` are exactly the payload's
balance above. ``M`` is positive definite for ``0 < a < L`` (the map from
``rdot`` to ``(xdot, v_J, adot)`` is injective and the stem's form
``[[1, 1/2], [1/2, 1/3]]`` is positive definite). ``A`` and ``M`` do not
depend on ``s``. The connection's curvature is
``dA_p/da = -c l mu_p' / (c l + mu_p)^2`` with ``mu_p' = c (1 - rho)``: an
isotropic paddle (``rho = 1``, constant total drag ``c L``) cannot swim, so the
crossbar's broadside drag is what makes this swimmer work.

Departures from the printed eqs. 4.21-4.25 (which state the same payload and
spring balance): (1) the printed model lumps the whole paddle into one body of
drag ``c r_2`` moving at ``xdot + rdot_1 - rdot_2``, so its metric
``mu (1, -1)^T (1, -1)`` has rank one (moving ``r_1`` and ``r_2`` together
moves nothing and costs nothing) and ``L`` never enters; we resolve the T into
its two bars, add the crossbar of height ``L - r_2`` with broadside drag
``rho c`` per unit length (``rho = 2``, the slender-body ratio the project's
Purcell swimmers use), and integrate the stem's drag along its deforming
length (the ``adot / 2`` and ``adot^2 / 3`` terms), which makes ``M`` positive
definite. (2) The sign of ``rdot_2`` in the paddle's velocity: with the stem
pointing away from the payload (no overlap of the bodies for any ``r_1 > 0``)
the stem's mean velocity is ``v_J + rdot_2 / 2``. (3) The world wrench
``omega`` of eqs. 4.23-4.25 is zero for a free swimmer (adding 4.23 and 4.24
and using 4.21 gives ``2 omega = 0``), so it is dropped; the printed
right-hand side of 4.25 (``... - rdot_2``) is read as a product. (4) The
thesis gives no value for the spring constant ``k`` (and names the damper
``c`` in the text, ``d`` in the equations); we use ``k = 1`` and damping
``d = 1``.

Pushmepullyou swimmer (§4.1.5.2, Avron & Raz's symmetrized Purcell swimmer)
---------------------------------------------------------------------------
A central link of length ``L`` on the x axis (drag ``L`` per unit velocity
along it); at its rear end a pair of links of length ``L`` opening
symmetrically at angles ``pi -+ r_p`` (thesis ``r_1``), at its front end a
pair opening at ``+- r_u`` (thesis ``r_2``). The mirror symmetry leaves only
motion along x. Unit drag per length along a link, ``rho`` (default 2) across
it. A link hinged at a joint moving at ``xdot`` and turning at ``rdot``: its
point at distance ``sigma`` moves at ``xdot (e_x . u)`` along it and
``xdot (e_x . n) + sigma rdot`` across it, with ``e_x . u = -cos r_p`` and
``e_x . n = sin r_p`` at the rear, ``cos r_u`` and ``-sin r_u`` at the front.
Integrating, the power is (``s_i, c_i = sin, cos`` of the thesis's ``r_i``)::

    P = a xdot^2 + 2 rho L^2 xdot (s_1 rdot_1 - s_2 rdot_2) + (2 rho L^3 / 3)(rdot_1^2 + rdot_2^2),
    a = L (1 + 2 (c_1^2 + rho s_1^2) + 2 (c_2^2 + rho s_2^2)).

Zero net force (``dP/dxdot = 0``) gives, for ``rho = 2``, exactly eqs.
4.26-4.28: ``xdot = alpha L (-s_1 rdot_1 + s_2 rdot_2)``, ``alpha = 1 / (1/2 + c_1^2
+ 2 s_1^2 + c_2^2 + 2 s_2^2)``. In general ``A = -w / a`` and
``M = (2 rho L^3 / 3) I - w^T w / a`` with ``w = rho L^2 (s_1, -s_2)``
(reordered to ``(r_u, r_p)``); ``M`` is positive definite
(``|w|^2 / a < rho L^3 / 2``). The passive pair's torque balance, spring
``k (r_1 - r_k)`` on the coordinate ``r_1`` (one spring for the pair), is
``(M rdot)_p = -k (r_1 - r_k)``, i.e. for ``rho = 2``::

    k (r_1 - r_k) = -2 L^2 s_1 xdot - (4/3) L^3 rdot_1,

each rear link contributing its lateral drag ``2 L (s_1 xdot + L rdot_1 / 2)``
at lever ``L / 2`` plus the rotational drag ``2 L^3 / 12`` about its centre.

Departures from the printed equations: eq. 4.29 reads
``k (r_1 - r_0) = -2 L^3 rdot_1 + 2 L^2 s_1 xdot + (L^3 / 12) rdot_1``. Its
``xdot`` term has the wrong sign (the resistance matrix of a Stokes body is
symmetric, Lorentz reciprocity: the ``rdot_1`` coefficient of the x force,
``+2 L^2 s_1`` in eq. 4.26, must equal the ``xdot`` coefficient of the joint
torque), and its ``rdot_1`` coefficient ``-23/12 L^3`` should be ``-4/3 L^3``
(``2 L^3 / 3`` per link: the lateral drag ratio 2 is missing from the rotation
term and the lever of the lateral force is ``L / 2``, not ``L``). Eqs. 4.30-4.31
inherit both. Also: ``= 0`` at the end of eq. 4.27 and the nested fraction
of eq. 4.28 are typesetting slips; ``2 L^2 s_2 - rdot_2`` in 4.26 is
``2 L^2 s_2 (-rdot_2)``; ``r_0`` in 4.29 is ``r_k``. The text's "exciting
``r_1`` and making ``r_2`` passive" contradicts its equations (spring on
``r_1``, ``r_u = r_2``, ``r_p = r_1``); we follow the equations. No damper is
mentioned: damping 0.

Purcell swimmers with passive joints (§4.1.5.3)
-----------------------------------------------
:class:`~geogait.systems.purcell.PurcellSwimmer` (the project's model of
[HC13]: drag ratio 2) with torsional springs ``k = 5`` at rest angle 0 on the
passive joints and no damper. "Segment length ``L = 1/(2N)``" is read as the
*half*-length of each of the ``N`` links (the ``[-L, L]`` link parametrization
of resistive-force integrals): links of length ``1/N``, total length 1, the
same swimmers as thesis chapter II (DESIGN.md §2). The factories take
``link_length`` to change that. The 3-link swimmer drives joint 0 with
``sin t``; joint 1 is passive. For the 9-link swimmer the text gives two drive
signals and no joint numbers; we drive the first two joints (0, 1) with
``[sin t, cos t]`` and leave the six joints of the tail passive (a chain
actuated at one end, like an elastic flagellum driven at its base, the SUDS
setting of few actuators and a high-dimensional passive shape); ``actuated=``
selects other joints.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from geogait import registry
from geogait.errors import refuse_unknown
from geogait.lie.groups import R1, LieGroup
from geogait.systems.base import StokesianSystem, check_shapes
from geogait.systems.plants import PassiveJointPlant
from geogait.systems.purcell import PurcellSwimmer

__all__ = [
    "LinearPassiveSwimmer", "PushmepullyouSwimmer", "SudsCase", "SUDS_SYSTEMS",
    "linear_passive_case", "pushmepullyou_case", "purcell3_passive_case", "purcell9_passive_case",
]


def _positive(who: str, name: str, value) -> float:
    if isinstance(value, bool) or not (np.isfinite(value) and value > 0):
        raise ValueError(f"{who}: {name} must be a positive finite number, got {value!r}")
    return float(value)


class LinearPassiveSwimmer(StokesianSystem):
    """The linear passive swimmer of thesis §4.1.5.1 (derivation in the module docstring).

    Shape ``r = (a, s)``: ``a`` the paddle's stem length (thesis ``r_2``,
    actuated, valid for ``0 < a < L``), ``s`` the spring-damper's length
    (thesis ``r_1``, passive). Moves on the line (group ``R1``, ``g = x`` of
    the payload); ``A`` is (..., 1, 2), ``M`` (..., 2, 2). The spring and
    damper belong to the plant (:func:`linear_passive_case`).

    Parameters
    ----------
    paddle_length : float
        ``L``, the paddle's total bar length (thesis 2).
    payload_length : float
        ``l``, the payload's length (drag ``c l``; thesis 0.5).
    drag : float
        ``c``, drag per unit length along a bar (thesis 1).
    drag_ratio : float
        Broadside / axial drag per unit length of the crossbar (default 2, slender-body theory).
    """

    shape_dim = 2
    group = R1

    def __init__(self, paddle_length: float = 2.0, payload_length: float = 0.5, drag: float = 1.0,
                 drag_ratio: float = 2.0):
        who = "LinearPassiveSwimmer"
        self.paddle_length = _positive(who, "paddle_length", paddle_length)
        self.payload_length = _positive(who, "payload_length", payload_length)
        self.drag = _positive(who, "drag", drag)
        self.drag_ratio = _positive(who, "drag_ratio", drag_ratio)

    def __repr__(self):
        return (f"LinearPassiveSwimmer(paddle_length={self.paddle_length}, "
                f"payload_length={self.payload_length}, drag={self.drag}, drag_ratio={self.drag_ratio})")

    def paddle_drag(self, a):
        """``mu_p(a) = c (rho (L - a) + a)``: the paddle's drag coefficient along x.

        Parameters
        ----------
        a : float or array_like
            The paddle's stem length (the actuated shape ``r_u``), in the units of ``L``;
            valid for ``0 < a < L``.

        Returns
        -------
        float or ndarray
            ``mu_p(a)``, the same shape as ``a``: drag force per unit velocity along x.
        """
        c, L, rho = self.drag, self.paddle_length, self.drag_ratio
        return c * (rho * (L - a) + a)

    def connection_and_metric(self, r):
        r = check_shapes(r, 2, "LinearPassiveSwimmer")
        c, L, l = self.drag, self.paddle_length, self.payload_length
        a = r[..., 0]
        mu_p = self.paddle_drag(a)
        total = c * l + mu_p
        A = np.zeros(r.shape[:-1] + (1, 2), dtype=r.dtype)
        A[..., 0, 0] = -0.5 * c * a / total
        A[..., 0, 1] = -mu_p / total
        Au, Ap = A[..., 0, 0], A[..., 0, 1]
        Ju, Jp = Au, Ap + 1.0  # junction velocity per unit (adot, sdot)
        M = np.empty(r.shape[:-1] + (2, 2), dtype=r.dtype)
        stem = 0.5 * c * a
        M[..., 0, 0] = (c * l * Au * Au + mu_p * Ju * Ju + 2.0 * stem * Ju
                        + c * (a / 3.0 + (L - a) / 12.0))
        M[..., 0, 1] = M[..., 1, 0] = c * l * Au * Ap + mu_p * Ju * Jp + stem * Jp
        M[..., 1, 1] = c * l * Ap * Ap + mu_p * Jp * Jp
        return A, M

    def connection(self, r):
        return self.connection_and_metric(r)[0]

    def metric(self, r):
        return self.connection_and_metric(r)[1]


class PushmepullyouSwimmer(StokesianSystem):
    """The symmetrized Purcell ("pushmepullyou") swimmer of thesis §4.1.5.2 (Avron & Raz 2008).

    Shape ``r = (r_u, r_p)``: ``r_u`` the opening angle of the front pair of
    links (thesis ``r_2``, actuated), ``r_p`` that of the rear pair (thesis
    ``r_1``, passive, sprung). Moves on the line (group ``R1``); ``A`` is
    (..., 1, 2), ``M`` (..., 2, 2). Derivation in the module docstring; for
    ``drag_ratio = 2`` the connection is eqs. 4.27-4.28.

    Parameters
    ----------
    link_length : float
        ``L``, the length of the central link and of each of the four arms (thesis 1).
    drag_ratio : float
        Lateral / longitudinal drag per unit length (default 2; longitudinal drag 1).
    """

    shape_dim = 2
    group = R1

    def __init__(self, link_length: float = 1.0, drag_ratio: float = 2.0):
        who = "PushmepullyouSwimmer"
        self.link_length = _positive(who, "link_length", link_length)
        self.drag_ratio = _positive(who, "drag_ratio", drag_ratio)

    def __repr__(self):
        return f"PushmepullyouSwimmer(link_length={self.link_length}, drag_ratio={self.drag_ratio})"

    def connection_and_metric(self, r):
        r = check_shapes(r, 2, "PushmepullyouSwimmer")
        L, rho = self.link_length, self.drag_ratio
        su, cu = np.sin(r[..., 0]), np.cos(r[..., 0])
        sp, cp = np.sin(r[..., 1]), np.cos(r[..., 1])
        a = L * (1.0 + 2.0 * (cp * cp + rho * sp * sp) + 2.0 * (cu * cu + rho * su * su))
        w = rho * L * L * np.stack([-su, sp], axis=-1)  # P = a xdot^2 + 2 xdot (w . rdot) + ...
        A = (-w / a[..., None])[..., None, :]
        M = -(w[..., :, None] * w[..., None, :]) / a[..., None, None]
        M = M + (2.0 * rho * L**3 / 3.0) * np.eye(2)
        return A, M

    def connection(self, r):
        return self.connection_and_metric(r)[0]

    def metric(self, r):
        return self.connection_and_metric(r)[1]


@dataclass(frozen=True)
class SudsCase:
    """One SUDS example of thesis §4.1.5: a plant and the thesis's drive of its actuated joints.

    Attributes
    ----------
    name : str
        The key in :data:`SUDS_SYSTEMS`.
    plant : PassiveJointPlant
        System, actuated joints, springs and dampers.
    actuated_gait : callable
        ``actuated_gait(phi)`` maps phases (...) in radians to set-points
        (..., n_u) of the actuated joints: the thesis's ``r_u(t)`` at ``t = phi``
        (use the driver's default period ``2 pi``).
    group : LieGroup
        The group the body moves on (``R1`` or SE(2)).
    description : str
        One line: what it is, with its constants.
    """

    name: str
    plant: PassiveJointPlant
    actuated_gait: Callable[[np.ndarray], np.ndarray]
    group: LieGroup
    description: str


def _offset_sine(offset: float, amplitude: float):
    def gait(phi):
        return (offset + amplitude * np.sin(np.asarray(phi, dtype=float)))[..., None]
    return gait


def _sin_cos(phi):
    phi = np.asarray(phi, dtype=float)
    return np.stack([np.sin(phi), np.cos(phi)], axis=-1)


def linear_passive_case(*, stiffness: float = 1.0, damping: float = 1.0, rest: float = 1.0,
                        **system_options) -> SudsCase:
    """§4.1.5.1: L = 2, l = 0.5, c = 1, d = 1, l_k = 1 (k = 1: the thesis gives none); r_u = 1 + sin(t)/2.

    Parameters
    ----------
    stiffness : float, keyword-only
        ``k``, the spring constant of the passive spring-damper, force per unit length
        (> 0; default 1, our choice: the thesis gives none).
    damping : float, keyword-only
        ``d``, its damping, force per unit rate of length (>= 0; default 1).
    rest : float, keyword-only
        ``l_k``, its rest length, in the units of ``L`` (default 1).
    **system_options
        Keywords of :class:`LinearPassiveSwimmer` (``paddle_length``, ``payload_length``,
        ``drag``, ``drag_ratio``) replacing the thesis's constants.

    Returns
    -------
    SudsCase
        The plant (stem length ``a`` actuated, spring length ``s`` passive) and the drive
        ``a = 1 + sin(phi) / 2``.

    Raises
    ------
    UnknownOptionError
        For a keyword that is none of the above (before anything is built).
    ValueError
        For a non-positive constant (``PlantError`` for a bad spring or damper).
    """
    refuse_unknown("linear_passive_case", system_options,
                   ("stiffness", "damping", "rest", "paddle_length", "payload_length", "drag", "drag_ratio"))
    system = LinearPassiveSwimmer(**system_options)
    plant = PassiveJointPlant(system, [True, False], stiffness=stiffness, rest=rest, damping=damping)
    return SudsCase(
        name="linear-passive", plant=plant, actuated_gait=_offset_sine(1.0, 0.5), group=system.group,
        description=(f"linear passive swimmer (thesis 4.1.5.1) on R1: T paddle stem a = 1 + sin(phi)/2 "
                     f"actuated, spring-damper length passive (k={stiffness:g}, d={damping:g}, "
                     f"l_k={rest:g}); {system!r}"))


def pushmepullyou_case(*, stiffness: float = 1.0, rest: float = 0.5, damping: float = 0.0,
                       **system_options) -> SudsCase:
    """§4.1.5.2: L = 1, k = 1, r_k = 0.5 rad, no damper; front pair r_u = 2 + sin(t)/2, rear pair passive.

    Parameters
    ----------
    stiffness : float, keyword-only
        ``k``, the torsional spring constant on the rear pair's angle (> 0; default 1).
    rest : float, keyword-only
        ``r_k``, the spring's rest angle, radians (default 0.5).
    damping : float, keyword-only
        Joint damping of the rear pair (>= 0; default 0: the thesis mentions no damper).
    **system_options
        Keywords of :class:`PushmepullyouSwimmer` (``link_length``, ``drag_ratio``) replacing
        the thesis's constants.

    Returns
    -------
    SudsCase
        The plant (front pair actuated, rear pair passive) and the drive ``r_u = 2 + sin(phi) / 2``
        (radians).

    Raises
    ------
    UnknownOptionError
        For a keyword that is none of the above (before anything is built).
    ValueError
        For a non-positive constant (``PlantError`` for a bad spring or damper).
    """
    refuse_unknown("pushmepullyou_case", system_options,
                   ("stiffness", "rest", "damping", "link_length", "drag_ratio"))
    system = PushmepullyouSwimmer(**system_options)
    plant = PassiveJointPlant(system, [True, False], stiffness=stiffness, rest=rest, damping=damping)
    return SudsCase(
        name="pushmepullyou", plant=plant, actuated_gait=_offset_sine(2.0, 0.5), group=system.group,
        description=(f"pushmepullyou swimmer (thesis 4.1.5.2) on R1: front pair 2 + sin(phi)/2 actuated, "
                     f"rear pair sprung (k={stiffness:g}, rest={rest:g} rad, d={damping:g}); {system!r}"))


def _purcell_case(name, n_links, actuated, gait, stiffness, damping, link_length, drag_ratio, method,
                  substeps):
    lengths = None if link_length is None else np.full(n_links, _positive(name, "link_length", link_length))
    system = PurcellSwimmer(n_links, drag_ratio, lengths=lengths)
    plant = PassiveJointPlant(system, actuated, stiffness=stiffness, rest=0.0, damping=damping,
                              method=method, substeps=substeps)
    act = np.flatnonzero(plant.actuated).tolist()
    pas = np.flatnonzero(plant.passive).tolist()
    return SudsCase(
        name=name, plant=plant, actuated_gait=gait, group=system.group,
        description=(f"{n_links}-link Purcell swimmer (thesis 4.1.5.3) on SE(2), link length "
                     f"{system.lengths[0]:.4g}: joints {act} actuated, joints {pas} passive with "
                     f"torsional springs k={stiffness:g} at rest angle 0"))


#: Steps per sample interval of the Purcell cases' midpoint integrator (3-link, 9-link). Their springs are
#: stiff against the links' drag (k / M_pp ~ 7e2 per time unit for the 3-link, up to ~8e3 at the 9-link's
#: tail), and the midpoint rule is A- but not L-stable: a start-up transient alternates about the
#: quasi-static passive angle instead of decaying at once. At 100 samples per cycle, noise-free, after the
#: first 20 samples the passive angles agree with a Radau solution (rtol 1e-10) to 2e-8 rad (3-link, 4
#: substeps; passive amplitude 1e-3 rad) and 8e-7 rad (9-link, 8 substeps; amplitude 8e-4 rad).
PURCELL_SUBSTEPS = (4, 8)


def purcell3_passive_case(*, stiffness: float = 5.0, damping: float = 0.0, link_length=None,
                          drag_ratio: float = 2.0, actuated=(True, False), method: str = "midpoint",
                          substeps: int = PURCELL_SUBSTEPS[0]) -> SudsCase:
    """§4.1.5.3: 3-link Purcell swimmer, joint 0 driven with sin(t), joint 1 passive (k = 5, rest 0).

    Parameters
    ----------
    stiffness : float, (n_p,) or (n_p, n_p), keyword-only
        Torsional spring constant(s) of the passive joints (> 0; default 5, thesis §4.1.5.3);
        rest angle 0.
    damping : float, (n_p,) or (n_p, n_p), keyword-only
        Damping of the passive joints (>= 0; default 0: no damper).
    link_length : float, keyword-only, optional
        Length of every link, body lengths (> 0); None (default): ``1 / N``, total length 1.
    drag_ratio : float, keyword-only
        Lateral / longitudinal drag per unit length (default 2).
    actuated : bool mask or indices, keyword-only
        The driven joints (default: ``(True, False)``, joint 0); the others are passive.
    method : str, keyword-only
        The integrator of :class:`~geogait.systems.plants.PassiveJointPlant`: ``"midpoint"``
        (default) or a :func:`scipy.integrate.solve_ivp` method name.
    substeps : int, keyword-only
        Midpoint steps per sample interval (default 4, see :data:`PURCELL_SUBSTEPS`).

    Returns
    -------
    SudsCase
        The plant and the drive ``sin(phi)`` of the actuated joints.

    Raises
    ------
    ValueError
        For a bad link length or drag ratio (``PlantError`` for a bad plant option).
    """
    return _purcell_case("purcell3-passive", 3, list(actuated), _offset_sine(0.0, 1.0), stiffness, damping,
                         link_length, drag_ratio, method, substeps)


def purcell9_passive_case(*, stiffness: float = 5.0, damping: float = 0.0, link_length=None,
                          drag_ratio: float = 2.0, actuated=(0, 1), method: str = "midpoint",
                          substeps: int = PURCELL_SUBSTEPS[1]) -> SudsCase:
    """§4.1.5.3: 9-link Purcell swimmer, joints 0, 1 driven with [sin(t), cos(t)], joints 2-7 passive (k = 5).

    Parameters
    ----------
    stiffness : float, (n_p,) or (n_p, n_p), keyword-only
        Torsional spring constant(s) of the passive joints (> 0; default 5, thesis §4.1.5.3);
        rest angle 0.
    damping : float, (n_p,) or (n_p, n_p), keyword-only
        Damping of the passive joints (>= 0; default 0: no damper).
    link_length : float, keyword-only, optional
        Length of every link, body lengths (> 0); None (default): ``1 / N``, total length 1.
    drag_ratio : float, keyword-only
        Lateral / longitudinal drag per unit length (default 2).
    actuated : bool mask or indices, keyword-only
        The driven joints (default: ``(0, 1)``); the others are passive.
    method : str, keyword-only
        The integrator of :class:`~geogait.systems.plants.PassiveJointPlant`: ``"midpoint"``
        (default) or a :func:`scipy.integrate.solve_ivp` method name.
    substeps : int, keyword-only
        Midpoint steps per sample interval (default 8, see :data:`PURCELL_SUBSTEPS`).

    Returns
    -------
    SudsCase
        The plant and the drive ``[sin(phi), cos(phi)]`` of the actuated joints.

    Raises
    ------
    ValueError
        For a bad link length or drag ratio (``PlantError`` for a bad plant option).
    """
    return _purcell_case("purcell9-passive", 9, list(actuated), _sin_cos, stiffness, damping, link_length,
                         drag_ratio, method, substeps)


#: name -> factory of the :class:`SudsCase` (keyword arguments override the thesis's constants): a live view
#: of the registry's kind ``"suds_system"`` (:mod:`geogait.registry`; plug-ins through ``geogait.suds_system``).
SUDS_SYSTEMS: Mapping[str, Callable[..., SudsCase]] = registry.view("suds_system")
