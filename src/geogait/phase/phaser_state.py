"""The state protocol of the Phaser (:mod:`geogait.data.fileio`): its configuration and fitted arrays.

:meth:`geogait.phase.phaser.Phaser.to_state` and
:meth:`~geogait.phase.phaser.Phaser.from_state` call these functions; a
saved Phaser phases new data bit-identically to the one that was saved.
"""

from __future__ import annotations

import numpy as np

from geogait.data.fileio import FileFormatError, check_kind, state_array, state_value
from geogait.phase.fourier import FourierSeries
from geogait.phase.phaser_input import PhaserError

__all__ = ["CONFIG", "LEGACY_CONFIG", "phaser_to_state", "phaser_from_state"]

#: the configuration entries of a Phaser's state (its constructor's keywords)
CONFIG = ("order", "section_channel", "section_direction", "section_level", "lowpass", "highpass",
          "weighted", "min_cycles", "expected_period", "adaptive_highpass", "channels", "dt")
#: values of configuration entries that states written before the entry existed lack: what the
#: estimator then did (no expected period; the full high-pass gain on every channel; the columns it
#: is given are the joints; no sampling interval, periods in samples)
LEGACY_CONFIG = {"expected_period": None, "adaptive_highpass": False, "channels": None, "dt": None}


def _config_value(phaser, name):
    """A configuration entry as a state holds it (``channels`` as a list)."""
    value = getattr(phaser, name)
    return list(value) if name == "channels" and value is not None else value


def phaser_to_state(phaser) -> dict:
    """Configuration and (when fitted) everything ``phase`` needs, as a state dict.

    For :func:`geogait.data.fileio.save_state`; :func:`phaser_from_state`
    rebuilds a Phaser whose ``phase`` and ``channel_phases`` are
    bit-identical to this one's.

    Parameters
    ----------
    phaser : Phaser
        The estimator, fitted or not.

    Returns
    -------
    dict
    """
    state = {"kind": "Phaser", "config": {name: _config_value(phaser, name) for name in CONFIG},
             "fitted": phaser.correction is not None}
    if phaser.correction is not None:
        state.update(
            n_channels=phaser.n_channels, cycles_seen=phaser.cycles_seen,
            samples_per_cycle=phaser.samples_per_cycle, mean=phaser.mean, scale=phaser.scale,
            channel_corrections=np.stack([c.coef[:, 0] for c in phaser.channel_corrections]),
            channel_offsets=phaser.channel_offsets, principal_mean=phaser.principal_mean,
            principal_axes=phaser.principal_axes, channel_weights=phaser.channel_weights,
            correction=phaser.correction.to_state(), offset=phaser.offset, section_events=phaser.section_events,
            highpass_floor=phaser.highpass_floor, harmonic_channels=phaser.harmonic_channels,
            channel_cycles=phaser.channel_cycles, sampling_interval=phaser.sampling_interval)
    return state


def phaser_from_state(cls, state):
    """Rebuild a Phaser from :func:`phaser_to_state`; a malformed state raises ``FileFormatError``.

    The configuration is re-validated by the constructor; the fitted
    arrays are checked for dtype, finiteness and consistent shapes
    (``n`` channels: ``mean``, ``scale``, ``channel_offsets``,
    ``channel_weights`` (n,), ``principal_mean`` (2n,), ``principal_axes``
    (2n, 2), ``channel_corrections`` (n, 2K+1)). States written before an
    entry existed still load: a missing configuration entry takes its
    value in :data:`LEGACY_CONFIG`, a missing ``highpass_floor`` is all
    zeros (the full high-pass), missing ``harmonic_channels`` are none,
    and missing ``channel_cycles`` and ``sampling_interval`` are unknown
    (``None``), so the phase is the one the state was written with.

    Parameters
    ----------
    cls : type
        :class:`~geogait.phase.phaser.Phaser` (or a subclass).
    state : dict
        From :func:`phaser_to_state`.

    Returns
    -------
    Phaser

    Raises
    ------
    FileFormatError
        When the state is malformed.
    """
    what = "Phaser.from_state"
    check_kind(state, "Phaser")
    config = state_value(state, "config", dict, what=what)
    unknown = set(config) - set(CONFIG)
    if unknown:
        raise FileFormatError(f"{what}: unknown configuration entries {sorted(unknown)}")
    try:
        phaser = cls(**{**LEGACY_CONFIG, **config})
    except PhaserError as exc:
        raise FileFormatError(f"{what}: invalid configuration: {exc}") from None
    if not state_value(state, "fitted", bool, what=what):
        return phaser
    n = state_value(state, "n_channels", int, what=what)
    if n < 1:
        raise FileFormatError(f"{what}: 'n_channels' must be >= 1, got {n}")
    vec = {key: state_array(state, key, what=what, shape=(n,))
           for key in ("mean", "scale", "channel_offsets", "channel_weights")}
    if not np.all(vec["scale"] > 0):
        raise FileFormatError(f"{what}: 'scale' must be positive")
    corrections = state_array(state, "channel_corrections", what=what, shape=(n, None))
    if corrections.shape[1] % 2 != 1:
        raise FileFormatError(f"{what}: 'channel_corrections' has shape {corrections.shape}; "
                              "expected (n, 2K+1)")
    phaser.n_channels = n
    phaser.cycles_seen = state_value(state, "cycles_seen", float, what=what)
    phaser.samples_per_cycle = state_value(state, "samples_per_cycle", float, what=what)
    if not phaser.samples_per_cycle > 0:
        raise FileFormatError(f"{what}: 'samples_per_cycle' must be positive")
    phaser.mean, phaser.scale = vec["mean"], vec["scale"]
    phaser.channel_corrections = [FourierSeries(c) for c in corrections]
    phaser.channel_offsets = vec["channel_offsets"]
    phaser.principal_mean = state_array(state, "principal_mean", what=what, shape=(2 * n,))
    phaser.principal_axes = state_array(state, "principal_axes", what=what, shape=(2 * n, 2))
    phaser.channel_weights = vec["channel_weights"]
    correction = FourierSeries.from_state(state.get("correction"))
    if correction.dim != 1:
        raise FileFormatError(f"{what}: 'correction' must be a scalar series, got dimension {correction.dim}")
    phaser.correction = correction
    phaser.offset = state_value(state, "offset", float, what=what)
    phaser.section_events = state_value(state, "section_events", int, what=what)
    floor = state_array(state, "highpass_floor", what=what, shape=(n,), optional=True)
    phaser.highpass_floor = np.zeros(n) if floor is None else floor
    if not np.all((phaser.highpass_floor >= 0) & (phaser.highpass_floor <= 1)):
        raise FileFormatError(f"{what}: 'highpass_floor' must lie in [0, 1]")
    harmonic = state_array(state, "harmonic_channels", what=what, kind="b", shape=(n,), optional=True)
    phaser.harmonic_channels = np.zeros(n, dtype=bool) if harmonic is None else harmonic
    phaser.channel_cycles = state_array(state, "channel_cycles", what=what, shape=(n,), optional=True)
    phaser.sampling_interval = state_value(state, "sampling_interval", (float, type(None)), what=what,
                                           optional=True)
    if phaser.sampling_interval is not None and not phaser.sampling_interval > 0:
        raise FileFormatError(f"{what}: 'sampling_interval' must be positive")
    if phaser.channels is not None and len(phaser.channels) != n:
        raise FileFormatError(f"{what}: the configuration reads {len(phaser.channels)} joints but the state "
                              f"has {n} channels")
    return phaser
