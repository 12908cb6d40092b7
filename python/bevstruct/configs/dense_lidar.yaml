# Settings for a dense multi-beam lidar (e.g. an Ouster OS2-64: 64 beams over
# 22.5 deg) mounted 0.5-1.0 m above the floor under a >= 2.4 m ceiling: the
# two height tests that need dense rings, both off by default. Measured
# on the simulated OS2-64 scenarios (BENCHMARKS.md, 3 seeds, loose F1
# Hough / LSD / RANSAC), reach-top filter alone -> with the height test:
#   garage      0.73 / 0.74 / 0.72  ->  0.82 / 0.85 / 0.87
#   laboratory  0.74 / 0.75 / 0.75  ->  0.83 / 0.85 / 0.84
#   corridor, classroom hallway      within +-0.01
# and with the height memory (height.memory.enabled, on by default
# whenever the height test runs):
#   garage      0.82 / 0.85 / 0.87  ->  0.86 / 0.89 / 0.90
#   laboratory  0.83 / 0.85 / 0.84  ->  0.85 / 0.87 / 0.87
# Not for sparse sensors: on the real 3D scans of ../shared/data the reach-top
# filter removed real walls (BENCHMARKS.md "3D scans and Ouster"); the height
# test rests on the same assumption (a wall's highest return within ~5 cm of the
# visible top; with 2 deg rings at 10 m it can sit 0.35 m under it).
# Use: bevstruct run SEQ --config configs/dense_lidar.yaml
flatten:
  # drop, per frame, 5 cm cells whose highest return stops short of what the
  # sensor sees there (low furniture and parked cars seen from far enough)
  reach_top_filter: true
height:
  # sample every map wall against the frame's per-cell heights; withhold walls
  # whose summed "low" length outweighs their "tall" length (map.json "clutter")
  enabled: true
