# The default scenario set of `ces-bench` (issue 5 section 3).
#
# Every law of controllers.default_laws on ISO 8608 classes B, C and D at 15 and 25 m/s,
# plus a cosine bump and a pothole, with the dynamic (reference) valve.  Chosen to finish
# in about a minute on a 2-core machine with 2 worker processes:
#   random roads: 8 s episodes, first 1 s left out of the metrics, seeds 0 and 1
#     (ISO 8608 roads need speed x duration >= 45.5 m: 120 m at 15 m/s);
#   bump and pothole: 3 s at 10 m/s, the event at 10 m (t = 1 s), one seed (the road is
#     deterministic and the oracle laws have no randomness);
#   the passive current sweep (Pareto curve) on every scenario;
#   variance gain with the map fidelity at 9 frequencies (1 s settling, 1 s measuring).
# Copy this file, edit it and run `ces-bench --config my_bench.yaml`.  Every key is
# documented in controllers/report/config.py (load_config); unknown keys are errors.

title: "CES semi-active suspension benchmark (default set)"
seeds: [0, 1]
processes: 2
mode: oracle            # oracle: true states; sensors: observation + Kalman filter

defaults:               # applied to every scenario unless it sets the key itself
  fidelity: dynamic     # dynamic | map | linear
  duration_s: 8.0
  discard_s: 1.0
  env: {}               # further EnvConfig overrides (car, damper, valve, sensors, reward, ...)

scenarios:
  - {name: B-15mps, road: {kind: iso8608, road_class: B, speed_m_s: 15.0}}
  - {name: B-25mps, road: {kind: iso8608, road_class: B, speed_m_s: 25.0}}
  - {name: C-15mps, road: {kind: iso8608, road_class: C, speed_m_s: 15.0}}
  - {name: C-25mps, road: {kind: iso8608, road_class: C, speed_m_s: 25.0}}
  - {name: D-15mps, road: {kind: iso8608, road_class: D, speed_m_s: 15.0}}
  - {name: D-25mps, road: {kind: iso8608, road_class: D, speed_m_s: 25.0}}
  - name: bump-10mps
    road: {kind: bump, speed_m_s: 10.0, event_height_m: 0.05, event_length_m: 0.5}
    duration_s: 3.0
    discard_s: 0.5
    seeds: [0]
  - name: pothole-10mps
    road: {kind: pothole, speed_m_s: 10.0, event_height_m: 0.04, event_length_m: 0.6}
    duration_s: 3.0
    discard_s: 0.5
    seeds: [0]

controllers: [default_laws]   # or names / {law: NAME, name: LABEL, mode: ..., <parameters>}

passive_sweep:                # constant currents drawn as the passive curve of the Pareto plot
  currents_a: [0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.6]
  reference_current_a: 0.3    # the passive reference of every index (scores 1)

frequency:                    # variance gain on sine roads (docs/model.md §8)
  enabled: true
  fidelity: map
  freq_hz: [0.5, 1.0, 1.5, 2.5, 4.0, 6.5, 10.0, 15.0, 20.0]
  amplitude_m: 0.005
  speed_m_s: 20.0
  settle_s: 1.0
  measure_s: 1.0
  controllers: all            # or a list of controller names
  env: {}
