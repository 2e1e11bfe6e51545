"""Road inputs: ISO 8608 random roads, discrete events and measured profiles.

Everything here is plain numpy/scipy (plus the compiled road interpolant the physics
core reads); it imports nothing of the physics, the environment or Gymnasium.
"""

from ces_env.roads.profile import (  # noqa: F401
    DEFAULT_DX_M,
    DEFAULT_EVENT_TOTAL_M,
    DEFAULT_LEAD_IN_M,
    DEFAULT_WAVINESS,
    ISO8608_BAND_CYCLES_PER_M,
    ISO8608_CLASSES,
    ISO8608_GD_N0_M3,
    MAX_SAMPLES,
    N0_CYCLES_PER_M,
    FloatArray,
    RoadProfile,
    cosine_bump,
    iso8608_band_variance,
    iso8608_classify,
    iso8608_fit,
    iso8608_psd,
    iso8608_road,
    log_chirp,
    pothole,
    road_from_csv,
    road_height_and_slope,
    road_to_csv,
    sine_road,
    spatial_psd,
    step,
)
