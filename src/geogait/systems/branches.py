"""A simulated "tree-branch robot" (thesis §3.9): a chain of revolute joints carrying random branches.

The thesis's robot was "built from Dynamixel modules and tree branches available
nearby" (a chain of three joints with branches fixed to them, Fig. 3.8); its
kinematics, mass distribution and materials were unknown to the optimiser. The
thesis gives no geometry, so this module samples one: a seeded, random,
drag-dominated (Stokesian) morphology for studying §3.9 in simulation.
Everything below is our choice; the constants that set it are named at the
top of the module with the reason for each.

Morphology
----------
* ``n_joints`` revolute joints (default 3) join ``n_joints + 1`` rigid bodies in
  a chain. Each body is a rigid *branch*: a polyline **stem** of 2–4 straight
  segments (relative lengths uniform in ``STEM_SEGMENT_LENGTHS``; each kink
  between consecutive segments a normal angle with sd ``KINK_SD``, clipped to
  ``±KINK_MAX``), plus 0–2 **side twigs**: straight segments that leave the
  stem at a uniformly random arclength (within ``TWIG_POSITIONS`` of the stem
  length, away from the joints), at an angle of magnitude uniform in
  ``TWIG_ANGLES`` (random side) to the stem segment they leave, with a length
  uniform in ``TWIG_LENGTHS`` times the stem's arclength. A branch whose
  chord (stem start to stem end) is shorter than ``MIN_CHORD_FRACTION`` of its
  arclength is resampled (a branch curled on itself is no limb).
* Each body has its own frame: origin at the start of its stem, x axis along
  its stem chord. Joint ``i`` connects the *end* of body ``i``'s stem to the
  *start* of body ``i + 1``'s stem. The direction of body ``i + 1``'s chord
  is that of body ``i``'s plus ``joint_offsets[i] + r_i``; the offsets are
  normal with sd ``JOINT_OFFSET_SD``, so ``r = 0`` is the robot as sampled,
  a random kinked chain, not a straight one.
* Scale: the sampled geometry is scaled so that the stem chords sum to 1
  (one **body length**, the unit of all lengths; angles in radians).
* Drag: every stem segment and every twig is one slender link of
  :class:`~geogait.systems.base.LinkedDragSwimmer` (linear resistive-force
  drag, 1 per unit length along a link, ``drag_ratio`` across it, default 2
  as the Purcell swimmer). Links do not interact hydrodynamically.
* Body frame (the frame whose motion ``A(r)`` describes), as the Purcell
  swimmer's (DESIGN.md §2) with chords in place of links: for odd
  ``n_joints`` (an even number of bodies) the middle joint, index
  ``n_joints // 2``, with its x axis along the mean of the directions of the
  chords of the two bodies beside it; for even ``n_joints`` (an odd number of
  bodies) the midpoint of the middle body's chord, along that chord. A chain of
  straight single-segment bodies without joint offsets is therefore exactly
  :class:`~geogait.systems.PurcellSwimmer` with ``n_joints + 1`` links.

Shape ``r`` (..., n_joints): relative joint rotations in radians. Like the
other built-in systems, :meth:`TreeBranchRobot.link_frames` is
complex-analytic in ``r`` (complex-step safe; see :mod:`geogait.systems.base`).
For plotting, :meth:`~geogait.systems.base.LinkedDragSwimmer.link_endpoints`
gives every segment's end points and :meth:`TreeBranchRobot.body_frames` every
body's frame; ``segment_body`` and ``segment_twig`` say which body each
segment belongs to and whether it is a twig.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from geogait.systems.base import LinkedDragSwimmer, check_shapes

__all__ = ["Branch", "TreeBranchRobot"]

# --- Morphology constants (our choices: the thesis shows a photo, no geometry) ---
#: inclusive range of the number of straight segments in a stem ("2-4" of the study's brief)
STEM_SEGMENTS = (2, 4)
#: relative stem-segment lengths (before scaling): up to 3:1 between segments, like sectioned branches
STEM_SEGMENT_LENGTHS = (0.5, 1.5)
#: sd of a kink between stem segments, rad (~23 deg: gently crooked, like foraged branches)
KINK_SD = 0.4
#: largest kink, rad (clips the normal's tail so a stem never folds back on itself)
KINK_MAX = 1.0
#: resample a branch whose chord is shorter than this fraction of its stem arclength
MIN_CHORD_FRACTION = 0.5
#: inclusive range of the number of side twigs per body ("0-2" of the brief)
TWIG_COUNT = (0, 2)
#: twig attachment point, as a fraction of stem arclength (kept away from the joints at the ends)
TWIG_POSITIONS = (0.15, 0.85)
#: magnitude of a twig's angle to its stem segment, rad (17-69 deg: the acute forks of real branching)
TWIG_ANGLES = (0.3, 1.2)
#: twig length as a fraction of its body's stem arclength ("short" side twigs)
TWIG_LENGTHS = (0.2, 0.5)
#: sd of the angle at which a branch is fixed to its joint at r = 0, rad (mounted by hand, unmeasured)
JOINT_OFFSET_SD = 0.4
#: tries before giving up on drawing a branch with a long enough chord (each fails with p << 1e-2)
_MAX_TRIES = 1000


def _as_vector(value, name: str, who: str = "Branch") -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{who}: {name} must be a 1-D array of finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True, eq=False)
class Branch:
    """The geometry of one rigid body of a :class:`TreeBranchRobot`, in body lengths and radians.

    Parameters
    ----------
    stem_lengths : (k,) positive
        Lengths of the stem's straight segments, from its start (the joint
        towards the previous body) to its end (the joint towards the next).
    kinks : (k - 1,)
        Turn from each stem segment's direction to the next one's (rad, counter-clockwise).
    twig_positions : (t,), optional
        Arclength along the stem, strictly inside ``(0, sum(stem_lengths))``, where each twig leaves.
    twig_angles : (t,), optional
        Direction of each twig relative to the stem segment it leaves (rad).
    twig_lengths : (t,) positive, optional
    """

    stem_lengths: np.ndarray
    kinks: np.ndarray
    twig_positions: np.ndarray = ()
    twig_angles: np.ndarray = ()
    twig_lengths: np.ndarray = ()

    def __post_init__(self):
        fields = {name: _as_vector(getattr(self, name), name) for name in
                  ("stem_lengths", "kinks", "twig_positions", "twig_angles", "twig_lengths")}
        for name, arr in fields.items():
            object.__setattr__(self, name, arr)
        L = self.stem_lengths
        if L.size < 1 or np.any(L <= 0):
            raise ValueError(f"Branch: stem_lengths must be one or more positive lengths, got {L!r}")
        if self.kinks.shape != (L.size - 1,):
            raise ValueError(f"Branch: kinks must have {L.size - 1} entries (one per pair of stem "
                             f"segments), got {self.kinks!r}")
        t = self.twig_positions.size
        if self.twig_angles.size != t or self.twig_lengths.size != t:
            raise ValueError(f"Branch: twig_positions, twig_angles and twig_lengths must have the same "
                             f"length, got {self.twig_positions!r}, {self.twig_angles!r}, {self.twig_lengths!r}")
        if np.any(self.twig_lengths <= 0):
            raise ValueError(f"Branch: twig_lengths must be positive, got {self.twig_lengths!r}")
        s = self.twig_positions
        if np.any(s <= 0) or np.any(s >= L.sum()):
            raise ValueError(f"Branch: twig_positions must lie strictly inside (0, {L.sum()!r}) "
                             f"(the stem's arclength), got {s!r}")

    @property
    def arclength(self) -> float:
        """Total length of the stem."""
        return float(self.stem_lengths.sum())

    def scaled(self, factor: float) -> "Branch":
        """The same branch with every length multiplied by ``factor``.

        Parameters
        ----------
        factor : float
            Scale of the stem lengths, twig positions and twig lengths (> 0); angles are kept.

        Returns
        -------
        Branch
            A new branch; this one is unchanged.
        """
        return Branch(self.stem_lengths * factor, self.kinks, self.twig_positions * factor,
                      self.twig_angles, self.twig_lengths * factor)

    def segments(self):
        """Segments in the branch's own frame (origin at the stem start, x axis along the chord).

        Returns ``centres`` (m, 2), ``angles`` (m,), ``lengths`` (m,), ``is_twig`` (m,) with the stem
        segments first (from start to end), then the twigs, and the chord length.
        """
        L = self.stem_lengths
        a = np.concatenate([[0.0], np.cumsum(self.kinks)])
        steps = L[:, None] * np.stack([np.cos(a), np.sin(a)], -1)
        starts = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)[:-1]])
        end = steps.sum(axis=0)
        chord = float(np.hypot(*end))
        if not chord > 1e-9 * L.sum():
            raise ValueError(f"Branch: the stem ends where it starts (chord length {chord!r}); "
                             f"its kinks {self.kinks!r} fold it onto itself")
        turn = np.arctan2(end[1], end[0])  # rotate the chord onto the x axis
        c, s = np.cos(turn), np.sin(turn)
        rot_t = np.array([[c, s], [-s, c]])  # R(-turn)
        a = a - turn
        starts = starts @ rot_t.T
        u = np.stack([np.cos(a), np.sin(a)], -1)
        centres = [starts + 0.5 * L[:, None] * u]
        angles, lengths = [a], [L]
        if self.twig_positions.size:
            cum = np.concatenate([[0.0], np.cumsum(L)])
            k = np.clip(np.searchsorted(cum, self.twig_positions, side="right") - 1, 0, L.size - 1)
            attach = starts[k] + (self.twig_positions - cum[k])[:, None] * u[k]
            ta = a[k] + self.twig_angles
            centres.append(attach + 0.5 * self.twig_lengths[:, None] * np.stack([np.cos(ta), np.sin(ta)], -1))
            angles.append(ta)
            lengths.append(self.twig_lengths)
        is_twig = np.arange(sum(x.size for x in lengths)) >= L.size
        return (np.concatenate(centres), np.concatenate(angles), np.concatenate(lengths), is_twig, chord)


def _sample_branch(rng: np.random.Generator) -> Branch:
    """One random branch (unscaled) from the module's morphology constants."""
    for _ in range(_MAX_TRIES):
        k = int(rng.integers(STEM_SEGMENTS[0], STEM_SEGMENTS[1] + 1))
        L = rng.uniform(*STEM_SEGMENT_LENGTHS, size=k)
        kinks = np.clip(rng.normal(0.0, KINK_SD, size=k - 1), -KINK_MAX, KINK_MAX)
        t = int(rng.integers(TWIG_COUNT[0], TWIG_COUNT[1] + 1))
        total = L.sum()
        positions = rng.uniform(*TWIG_POSITIONS, size=t) * total
        angles = rng.choice([-1.0, 1.0], size=t) * rng.uniform(*TWIG_ANGLES, size=t)
        lengths = rng.uniform(*TWIG_LENGTHS, size=t) * total
        branch = Branch(L, kinks, positions, angles, lengths)
        if branch.segments()[-1] >= MIN_CHORD_FRACTION * total:
            return branch
    raise RuntimeError(f"could not draw a branch with chord >= {MIN_CHORD_FRACTION} of its arclength "
                       f"in {_MAX_TRIES} tries")  # pragma: no cover - probability ~0


class TreeBranchRobot(LinkedDragSwimmer):
    """A Stokesian chain of ``n_joints`` revolute joints whose bodies are random branches (thesis §3.9).

    See the module docstring for the morphology, the scale (stem chords sum to
    one body length) and the body frame.

    Parameters
    ----------
    seed : int >= 0
        Seed of ``numpy.random.default_rng`` that draws the morphology; the same
        seed (and ``n_joints``) gives the same robot.
    n_joints : int >= 1
        Number of joints (shape variables); the robot has ``n_joints + 1`` bodies.
    drag_ratio : float > 0
        Lateral / longitudinal drag per unit length of every segment (default 2, as Purcell).

    Attributes
    ----------
    seed : int or None (None for :meth:`from_geometry`)
    n_joints, shape_dim : int
    branches : tuple of :class:`Branch`, one per body, in body lengths
    joint_offsets : (n_joints,) relative chord rotation at each joint at ``r = 0`` (rad)
    chord_lengths : (n_joints + 1,) stem chord of each body
    lengths : (N,) length of every segment (drag link), body by body, stems before twigs
    segment_body : (N,) int, the body each segment belongs to
    segment_twig : (N,) bool, whether a segment is a twig (else a stem segment)
    segment_centres : (N, 2), segment_angles : (N,)
        Each segment's centre and direction in its body's frame (stem start, x along the chord).
    drag_ratio : float
    """

    def __init__(self, seed: int = 0, n_joints: int = 3, drag_ratio: float = 2.0):
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValueError(f"TreeBranchRobot: seed must be a non-negative integer, got {seed!r}")
        n_joints = self._check_n_joints(n_joints)
        rng = np.random.default_rng(int(seed))
        branches = [_sample_branch(rng) for _ in range(n_joints + 1)]
        offsets = rng.normal(0.0, JOINT_OFFSET_SD, size=n_joints)
        scale = 1.0 / sum(b.segments()[-1] for b in branches)
        self._build([b.scaled(scale) for b in branches], offsets, drag_ratio)
        self.seed = int(seed)

    @classmethod
    def from_geometry(cls, branches, joint_offsets=None, *, drag_ratio: float = 2.0,
                      normalize: bool = False) -> "TreeBranchRobot":
        """A robot with explicit geometry instead of a random one.

        Parameters
        ----------
        branches : sequence of :class:`Branch`, at least two
            The bodies, in chain order; ``len(branches) - 1`` joints.
        joint_offsets : (len(branches) - 1,), optional
            Relative chord rotation at each joint at ``r = 0`` (rad); default zeros.
        drag_ratio : float > 0
        normalize : bool
            Scale the geometry so that the stem chords sum to 1 (as the random robots);
            by default the lengths are taken as given (body lengths).
        """
        branches = list(branches)
        if len(branches) < 2 or not all(isinstance(b, Branch) for b in branches):
            raise ValueError(f"TreeBranchRobot.from_geometry: branches must be two or more Branch "
                             f"objects, got {branches!r}")
        n_joints = len(branches) - 1
        if joint_offsets is None:
            joint_offsets = np.zeros(n_joints)
        joint_offsets = _as_vector(joint_offsets, "joint_offsets", "TreeBranchRobot.from_geometry")
        if joint_offsets.shape != (n_joints,):
            raise ValueError(f"TreeBranchRobot.from_geometry: joint_offsets must have {n_joints} "
                             f"entries (one per joint), got {joint_offsets!r}")
        if normalize:
            scale = 1.0 / sum(b.segments()[-1] for b in branches)
            branches = [b.scaled(scale) for b in branches]
        self = cls.__new__(cls)
        self._build(branches, joint_offsets, drag_ratio)
        self.seed = None
        return self

    @staticmethod
    def _check_n_joints(n_joints) -> int:
        if isinstance(n_joints, (bool, np.bool_)) or not isinstance(n_joints, numbers.Integral) or n_joints < 1:
            raise ValueError(f"TreeBranchRobot: n_joints must be an integer >= 1, got {n_joints!r}")
        return int(n_joints)

    def _build(self, branches, joint_offsets, drag_ratio):
        if not (isinstance(drag_ratio, numbers.Real) and np.isfinite(drag_ratio) and drag_ratio > 0):
            raise ValueError(f"TreeBranchRobot: drag_ratio must be a positive finite number, got {drag_ratio!r}")
        parts = [b.segments() for b in branches]
        lengths = np.concatenate([q[2] for q in parts])
        super().__init__(lengths, drag_ratio)
        B = len(branches)
        n = B - 1
        self.n_joints = self.shape_dim = n
        self.branches = tuple(branches)
        self.joint_offsets = np.array(joint_offsets, dtype=float)
        self.chord_lengths = np.array([q[4] for q in parts])
        self.segment_body = np.concatenate([np.full(q[2].size, b) for b, q in enumerate(parts)])
        self.segment_twig = np.concatenate([q[3] for q in parts])
        self.segment_centres = np.concatenate([q[0] for q in parts])
        self.segment_angles = np.concatenate([q[1] for q in parts])

        # Chord angles in a chain frame: phi_b = Phi0_b + S[b] @ r (body 0 at angle 0).
        S = np.tril(np.ones((B, n)), -1)
        phi0 = np.concatenate([[0.0], np.cumsum(self.joint_offsets)])
        before = np.tril(np.ones((B, B)), -1)  # origin of body b = sum_{k<b} chord_k u(phi_k)
        if n % 2:  # even number of bodies: the middle joint, along the mean of the chords beside it
            m = B // 2
            ang_w, ang_0 = 0.5 * (S[m - 1] + S[m]), 0.5 * (phi0[m - 1] + phi0[m])
            pt_w = before[m]
        else:  # odd number of bodies: the middle chord's midpoint and direction
            m = B // 2
            ang_w, ang_0 = S[m], phi0[m]
            pt_w = before[m] + 0.5 * np.eye(B)[m]
        # Angles of the body frames relative to the reference frame: gamma = g0 + G @ r.
        self._G = S - ang_w  # (B, n)
        self._g0 = phi0 - ang_0  # (B,)
        # Body origins in the reference frame: O_b = sum_k W[b, k] u(gamma_k).
        self._W = (before - pt_w) * self.chord_lengths  # (B, B)
        self._Gs = self._G[self.segment_body]  # (N, n)

    def __repr__(self):
        return f"TreeBranchRobot(seed={self.seed}, n_joints={self.n_joints}, drag_ratio={self.drag_ratio})"

    def _frames(self, r):
        gamma = self._g0 + r @ self._G.T  # (..., B)
        c, s = np.cos(gamma), np.sin(gamma)
        u = np.stack([c, s], -1)
        uperp = np.stack([-s, c], -1)
        return gamma, u, uperp, self._W @ u

    def body_frames(self, r):
        """Origin (stem start) (..., B, 2) and x-axis angle (chord direction) (..., B) of every body.

        In the body frame of the robot (see the module docstring), body lengths and radians.

        Parameters
        ----------
        r : array_like, shape (..., n_joints)
            Joint angles, radians (may be complex: complex step).

        Returns
        -------
        origins : ndarray, shape (..., n_joints + 1, 2)
            Each body's stem start, body lengths.
        gamma : ndarray, shape (..., n_joints + 1)
            Each body's chord direction, radians.
        """
        r = check_shapes(r, self.shape_dim, "TreeBranchRobot.body_frames")
        gamma, _, _, origins = self._frames(r)
        return origins, gamma

    def link_frames(self, r):
        r = check_shapes(r, self.shape_dim, "TreeBranchRobot.link_frames")
        batch = r.shape[:-1]
        B, n = self._G.shape
        gamma, u, uperp, origins = self._frames(r)
        # d origin_b / dr_j = sum_k W[b, k] uperp_k G[k, j]
        X = (uperp[..., :, :, None] * self._G[:, None, :]).reshape(batch + (B, 2 * n))
        d_origins = (self._W @ X).reshape(batch + (B, 2, n))
        sb = self.segment_body
        cx, cy = self.segment_centres[:, :1], self.segment_centres[:, 1:]
        ub, upb = u[..., sb, :], uperp[..., sb, :]
        # centre = origin_b + R(gamma_b) c = origin_b + cx u_b + cy uperp_b
        p = origins[..., sb, :] + cx * ub + cy * upb
        beta = gamma[..., sb] + self.segment_angles
        dp = d_origins[..., sb, :, :] + (cx * upb - cy * ub)[..., None] * self._Gs[:, None, :]
        dbeta = np.broadcast_to(self._Gs, beta.shape + (n,))
        return p, beta, dp, dbeta
