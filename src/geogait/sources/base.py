"""The trial-source protocol: what the optimizer (or a user's loop) needs from a source of trials.

A trial source has one method, ``run(gait, cycles, rng=None, *, seed=None)
-> Trajectory``: drive ``gait`` (a callable of phase in radians returning the
actuated joints' angles, or a :class:`~geogait.optimize.proposal.Proposal`,
whose ``gait`` is used) for ``cycles`` cycles and return what was recorded.
Randomness (a simulator's noise) comes from ``rng``, a
:class:`numpy.random.Generator`, or from ``seed``; with neither, a fresh seed
is drawn from the operating system's entropy and recorded, so every trial
can be repeated. Every source records the seed of its last trial as
``last_seed`` (None when it was given an ``rng``, whose seed it cannot know).

The sources: :class:`geogait.sources.simulated.SimulatedTrialSource` (a
plant driven along a noisy copy of the gait, eq. 2.18),
:class:`geogait.sources.recorded.RecordedTrialSource` (trials recorded
elsewhere), :class:`geogait.sources.mujoco.MuJoCoTrialSource` and
:class:`geogait.sources.hardware.source.HardwareTrialSource` (a robot).
"""

from __future__ import annotations

import numbers
from typing import Protocol, runtime_checkable

import numpy as np

from geogait.data.trajectory import Trajectory
from geogait.errors import InputError, InputTypeError

__all__ = ["TrialSource", "trial_rng", "gait_callable"]


@runtime_checkable
class TrialSource(Protocol):
    """Anything that can run a gait for some cycles and return the record.

    ``isinstance(obj, TrialSource)`` checks that ``obj`` has a ``run`` method.
    """

    def run(self, gait, cycles: float, rng: np.random.Generator | None = None, *,
            seed: int | None = None) -> Trajectory:
        """Run ``gait`` for ``cycles`` cycles and return the recorded trajectory.

        Parameters
        ----------
        gait : callable or Proposal
            Phase in radians, shape ``(K,)`` -> joint angles, shape ``(K, n_u)``.
        cycles : float
            Nominal cycles to run.
        rng : numpy.random.Generator, optional
            The source of randomness (a simulator's noise).
        seed : int, optional
            Instead of ``rng``: the seed of a fresh generator.

        Returns
        -------
        Trajectory
            What was recorded.
        """
        ...


def trial_rng(who: str, rng=None, seed=None) -> tuple[np.random.Generator, int | None]:
    """The generator of one trial and the seed to record for it.

    Parameters
    ----------
    who : str
        The caller, for messages (``"SimulatedTrialSource.run"``).
    rng : numpy.random.Generator, optional
        Used as it is (the recorded seed is then None: a generator does not know its seed).
    seed : int, optional
        A non-negative integer: a fresh ``numpy.random.default_rng(seed)``.

    Returns
    -------
    rng : numpy.random.Generator
        ``rng``, or a generator seeded with ``seed``, or (with neither) with a seed drawn from the
        operating system's entropy.
    seed : int or None
        The seed used (None when ``rng`` was given).

    Raises
    ------
    InputError
        If both are given, or ``seed`` is negative.
    InputTypeError
        If ``rng`` is not a Generator or ``seed`` not an integer.
    """
    if rng is not None and seed is not None:
        raise InputError(f"{who}: give rng or seed, not both")
    if rng is not None:
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"{who}: rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
                                 f"got {type(rng).__name__}")
        return rng, None
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)  # fresh, and recorded: the trial can be repeated
    elif isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise InputTypeError(f"{who}: seed must be a non-negative integer, got {type(seed).__name__} {seed!r:.60}")
    elif seed < 0:
        raise InputError(f"{who}: seed must be a non-negative integer, got {seed}")
    seed = int(seed)
    return np.random.default_rng(seed), seed


def gait_callable(who: str, gait):
    """``gait`` as a callable of phase: itself, or the ``gait`` of a proposal.

    Parameters
    ----------
    who : str
        The caller, for messages.
    gait : callable or Proposal
        A callable of phase, or an object with a callable ``gait`` and ``params``
        (a :class:`~geogait.optimize.proposal.Proposal`).

    Returns
    -------
    callable
        Phase in radians -> joint angles.

    Raises
    ------
    InputTypeError
        If ``gait`` is neither.
    """
    if callable(gait):
        return gait
    inner = getattr(gait, "gait", None)
    if callable(inner) and hasattr(gait, "params"):
        return inner
    raise InputTypeError(f"{who}: gait must be a callable of phase (radians, shape (K,)) returning joint angles "
                         f"(K, n), or a Proposal, got {type(gait).__name__}")
