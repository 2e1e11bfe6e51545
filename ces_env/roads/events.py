"""Discrete events and deterministic test roads: bump, pothole, step, sine and log chirp.

Each generator returns a :class:`ces_env.roads.profile.RoadProfile` that starts at
``s = 0`` with a flat lead-in (time for controllers, observers and filters to settle),
then the feature, on a uniform grid. Units are SI (m). Imports numpy and
:mod:`ces_env.roads.profile` (and the validation helpers) only.
"""

from __future__ import annotations

import numpy as np

from ces_env.common.validation import finite as _finite
from ces_env.common.validation import non_negative as _non_negative
from ces_env.common.validation import positive as _positive
from ces_env.roads.profile import DEFAULT_DX_M, FloatArray, RoadProfile, _n_intervals

__all__ = [
    "DEFAULT_EVENT_TOTAL_M",
    "DEFAULT_LEAD_IN_M",
    "cosine_bump",
    "log_chirp",
    "pothole",
    "sine_road",
    "step",
]

#: Default flat lead-in (m) before a discrete event. [est] 0.5 s at 20 m/s, 1 s at
#: 10 m/s: time for controllers, observers and filters to settle on a flat road.
DEFAULT_LEAD_IN_M: float = 10.0

#: Default total length (m) of a discrete-event road. [est] leaves about 50 m of flat
#: road after the event: 2.5 s at 20 m/s, about three periods of the 1.1 Hz body mode
#: of the benchmark quarter car (docs/model.md §4) to ring down.
DEFAULT_EVENT_TOTAL_M: float = 60.0


def _event_grid(
    total_length_m: float, dx_m: float, lead_in_m: float, feature_m: float, feature_name: str
) -> tuple[FloatArray, float, float]:
    total = _positive("total_length_m", total_length_m)
    dx = _positive("dx_m", dx_m)
    lead = _non_negative("lead_in_m", lead_in_m)
    if 0.0 < feature_m < dx:
        raise ValueError(
            f"{feature_name}={feature_m!r} m is shorter than dx_m={dx!r} m: the grid cannot "
            f"resolve it (allowed {feature_name} >= dx_m)"
        )
    if lead + feature_m > total + 1e-12 * total:
        raise ValueError(
            f"total_length_m={total!r} m must be >= lead_in_m + {feature_name} = "
            f"{lead!r} + {feature_m!r} = {lead + feature_m!r} m"
        )
    m = _n_intervals(total, dx, "total_length_m")
    return dx * np.arange(m + 1, dtype=np.float64), dx, lead


def _check_resolved(dx: float, wavelength_m: float, what: str) -> None:
    """ValueError unless the grid spacing ``dx`` [m] gives 4 samples per ``wavelength_m``."""
    if dx > 0.25 * wavelength_m:
        raise ValueError(
            f"dx_m={dx!r} m does not resolve {what}: allowed dx_m <= "
            f"{0.25 * wavelength_m!r} m (4 samples per wavelength)"
        )


def _raised_cosine_event(
    name: str,
    sign: float,
    size_field: str,
    size_m: float,
    length_m: float,
    lead_in_m: float,
    total_length_m: float,
    dx_m: float,
) -> RoadProfile:
    """Flat road with one raised-cosine pulse of height ``sign * size_m`` (bump or pothole).

    ``h(s) = sign H (1 - cos(2 pi (s - s_0) / L)) / 2`` for ``s_0 <= s <= s_0 + L``,
    ``s_0 = lead_in_m``; zero elsewhere. ``size_field`` names ``size_m`` in the messages
    (``height_m`` of a bump, ``depth_m`` of a pothole).
    """
    size = _positive(size_field, size_m)
    length = _positive("length_m", length_m)
    s, dx, lead = _event_grid(total_length_m, dx_m, lead_in_m, length, "length_m")
    x = (s - lead) / length
    on = (x >= 0.0) & (x <= 1.0)
    pulse = np.where(on, 0.5 * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)
    return RoadProfile(name, 0.0, dx, sign * size * pulse)


def cosine_bump(
    height_m: float = 0.05,
    length_m: float = 0.5,
    *,
    lead_in_m: float = DEFAULT_LEAD_IN_M,
    total_length_m: float = DEFAULT_EVENT_TOTAL_M,
    dx_m: float = DEFAULT_DX_M,
) -> RoadProfile:
    """Flat road with one raised-cosine bump.

    ``h(s) = H (1 - cos(2 pi (s - s_b) / L_b)) / 2`` for ``s_b <= s <= s_b + L_b``,
    ``s_b = lead_in_m``; zero elsewhere (a standard smooth discrete event, docs/model.md §5
    companion test input).

    Parameters
    ----------
    height_m : float, optional
        Peak height H [m], > 0. Default 0.05 m [est: a prefabricated rubber speed bump
        is about 50 mm high and 0.3-0.6 m long].
    length_m : float, optional
        Bump length L_b [m], > 0. Default 0.5 m [est, as above].
    lead_in_m : float, optional
        Flat distance before the bump [m], >= 0. Default 10 m [est].
    total_length_m : float, optional
        Road length [m]; >= lead_in_m + length_m. Default 60 m [est].
    dx_m : float, optional
        Grid spacing [m], > 0. Default 0.01 m [est].

    Returns
    -------
    RoadProfile
    """
    return _raised_cosine_event("cosine-bump", 1.0, "height_m", height_m, length_m, lead_in_m,
                                total_length_m, dx_m)


def pothole(
    depth_m: float = 0.05,
    length_m: float = 0.6,
    *,
    lead_in_m: float = DEFAULT_LEAD_IN_M,
    total_length_m: float = DEFAULT_EVENT_TOTAL_M,
    dx_m: float = DEFAULT_DX_M,
) -> RoadProfile:
    """Flat road with one pothole, a negative raised cosine.

    ``h(s) = -D (1 - cos(2 pi (s - s_p) / L_p)) / 2`` for ``s_p <= s <= s_p + L_p``,
    ``s_p = lead_in_m``; zero elsewhere. Real potholes have sharp edges; the cosine is
    a smoothed stand-in (a point-contact tyre cannot envelope an edge anyway).

    Parameters
    ----------
    depth_m : float, optional
        Depth D [m], > 0. Default 0.05 m [est: road potholes are typically 25-100 mm
        deep and 0.3-1 m across].
    length_m : float, optional
        Length L_p [m], > 0. Default 0.6 m [est, as above].
    lead_in_m : float, optional
        Flat distance before the pothole [m], >= 0. Default 10 m [est].
    total_length_m : float, optional
        Road length [m]; >= lead_in_m + length_m. Default 60 m [est].
    dx_m : float, optional
        Grid spacing [m], > 0. Default 0.01 m [est].

    Returns
    -------
    RoadProfile
    """
    return _raised_cosine_event("pothole", -1.0, "depth_m", depth_m, length_m, lead_in_m,
                                total_length_m, dx_m)


def step(
    height_m: float = 0.03,
    rise_length_m: float = 0.1,
    *,
    lead_in_m: float = DEFAULT_LEAD_IN_M,
    total_length_m: float = DEFAULT_EVENT_TOTAL_M,
    dx_m: float = DEFAULT_DX_M,
) -> RoadProfile:
    """Flat road with a smoothed step up (or down, for a negative height).

    ``h(s) = H (1 - cos(pi (s - s_0) / L_r)) / 2`` for ``s_0 <= s <= s_0 + L_r``,
    0 before, H after; ``s_0 = lead_in_m``. The half-cosine rise has continuous slope
    at both ends.

    Parameters
    ----------
    height_m : float, optional
        Step height H [m], non-zero (negative steps down). Default 0.03 m [est: a kerb
        ramp or pavement joint of 20-40 mm].
    rise_length_m : float, optional
        Rise length L_r [m], > 0. Default 0.1 m [est: of the order of a car tyre's
        contact-patch length, 0.1-0.2 m, over which a real tyre smooths a sharp edge].
    lead_in_m : float, optional
        Flat distance before the step [m], >= 0. Default 10 m [est].
    total_length_m : float, optional
        Road length [m]; >= lead_in_m + rise_length_m. Default 60 m [est].
    dx_m : float, optional
        Grid spacing [m], > 0. Default 0.01 m [est].

    Returns
    -------
    RoadProfile
    """
    hs = _finite("height_m", height_m)
    if hs == 0.0:
        raise ValueError("height_m must be non-zero (allowed range: any finite value != 0)")
    lr = _positive("rise_length_m", rise_length_m)
    s, dx, lead = _event_grid(total_length_m, dx_m, lead_in_m, lr, "rise_length_m")
    x = np.clip((s - lead) / lr, 0.0, 1.0)
    return RoadProfile("step", 0.0, dx, hs * 0.5 * (1.0 - np.cos(np.pi * x)))


def sine_road(
    amplitude_m: float = 0.01,
    wavelength_m: float = 10.0,
    *,
    lead_in_m: float = DEFAULT_LEAD_IN_M,
    total_length_m: float = 210.0,
    dx_m: float = DEFAULT_DX_M,
) -> RoadProfile:
    """Flat lead-in followed by a sinusoidal road to the end.

    ``h(s) = A sin(2 pi (s - s_0) / lambda)`` for ``s >= s_0 = lead_in_m``, 0 before.
    The height is continuous at ``s_0``; the slope jumps there from 0 to
    ``2 pi A / lambda``.

    Parameters
    ----------
    amplitude_m : float, optional
        Amplitude A [m], > 0. Default 0.01 m [est: a mild steady-state test input].
    wavelength_m : float, optional
        Wavelength lambda [m], > 0. Default 10 m [est: 1 Hz at 10 m/s, near the body
        mode of the benchmark quarter car, docs/model.md §4].
    lead_in_m : float, optional
        Flat distance before the sine [m], >= 0. Default 10 m [est].
    total_length_m : float, optional
        Road length [m]; > lead_in_m. Default 210 m [est: 20 wavelengths after the
        lead-in].
    dx_m : float, optional
        Grid spacing [m], > 0. Default 0.01 m [est].

    Returns
    -------
    RoadProfile
    """
    a = _positive("amplitude_m", amplitude_m)
    lam = _positive("wavelength_m", wavelength_m)
    _check_resolved(_positive("dx_m", dx_m), lam, f"wavelength_m={lam!r} m")
    lead_in = _non_negative("lead_in_m", lead_in_m)
    total = _positive("total_length_m", total_length_m)
    if not total > lead_in:
        raise ValueError(
            f"total_length_m={total!r} m must be > lead_in_m={lead_in!r} m for a sine section"
        )
    s, dx, lead = _event_grid(total, dx_m, lead_in, 0.0, "the sine section")
    h = np.where(s >= lead, a * np.sin(2.0 * np.pi * (s - lead) / lam), 0.0)
    return RoadProfile("sine", 0.0, dx, h)


def log_chirp(
    amplitude_m: float = 0.01,
    wavelength_start_m: float = 20.0,
    wavelength_end_m: float = 0.5,
    *,
    sweep_length_m: float = 500.0,
    lead_in_m: float = DEFAULT_LEAD_IN_M,
    dx_m: float = DEFAULT_DX_M,
) -> RoadProfile:
    """Flat lead-in followed by a sine swept logarithmically in spatial frequency.

    With ``x = s - lead_in_m`` in ``[0, L_s]``, ``n_a = 1 / wavelength_start``,
    ``r = wavelength_start / wavelength_end``:

    ``n(x) = n_a r^(x / L_s)`` (local spatial frequency, cycles/m),

    ``h = A sin(phi(x))``, ``phi(x) = 2 pi n_a L_s (r^(x/L_s) - 1) / ln r``
    (the integral of ``2 pi n``), so equal distance covers equal ratios of frequency.
    The road ends with the sweep (total length ``lead_in_m + sweep_length_m``).

    Parameters
    ----------
    amplitude_m : float, optional
        Amplitude A [m], > 0. Default 0.01 m [est].
    wavelength_start_m : float, optional
        Local wavelength at the start of the sweep [m], > 0. Default 20 m [est: 0.5 Hz at
        10 m/s].
    wavelength_end_m : float, optional
        Local wavelength at the end of the sweep [m], > 0 and != start. Default 0.5 m
        [est: 20 Hz at 10 m/s, above the 11.7 Hz wheel hop of docs/model.md §4].
    sweep_length_m : float, optional
        Length of the sweep [m], > 0. Default 500 m [est].
    lead_in_m : float, optional
        Flat distance before the sweep [m], >= 0. Default 10 m [est].
    dx_m : float, optional
        Grid spacing [m], > 0; must resolve the shortest wavelength
        (``dx_m <= wavelength / 4``). Default 0.01 m [est].

    Returns
    -------
    RoadProfile
    """
    a = _positive("amplitude_m", amplitude_m)
    la = _positive("wavelength_start_m", wavelength_start_m)
    lb = _positive("wavelength_end_m", wavelength_end_m)
    if la == lb:
        raise ValueError(
            f"wavelength_end_m must differ from wavelength_start_m={la!r} for a sweep "
            f"(use sine_road for a constant wavelength), got {lb!r}"
        )
    ls = _positive("sweep_length_m", sweep_length_m)
    dx = _positive("dx_m", dx_m)
    _check_resolved(dx, min(la, lb), f"the shortest wavelength {min(la, lb)!r} m")
    lead = _non_negative("lead_in_m", lead_in_m)
    s, dx, lead = _event_grid(lead + ls, dx, lead, ls, "sweep_length_m")
    x = np.clip(s - lead, 0.0, ls)
    r = la / lb
    phi = 2.0 * np.pi * (1.0 / la) * ls * (r ** (x / ls) - 1.0) / np.log(r)
    h = np.where(s >= lead, a * np.sin(phi), 0.0)
    return RoadProfile("log-chirp", 0.0, dx, h)
