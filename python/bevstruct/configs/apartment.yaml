# Settings for small rooms with short wall pieces: apartments, offices with
# door jambs and wall stubs (measured on the R2V plans, see
# BENCHMARKS.md "R2V floor plans"). The defaults are tuned on halls and
# garages, where a short straight piece is more often a car flank or a
# shelf than a wall, and never confirm a wall under 0.8 m: in the R2V walks
# the visible wall faces of 0.3-0.8 m (door jambs, stubs) were 13 % of the
# ground-truth length (Hough, 40 plans) and every one of them was missed.
# Use: bevstruct run SEQ --config configs/apartment.yaml --detector hough
global_:
  min_confirm_length_m: 0.3   # default 0.8
post:
  clutter:
    # Only acts with the height test on (height.enabled, dense rings). The
    # corner rule spreads a "low clutter" verdict to walls with no tall
    # evidence that meet a low object end to end: right for car rows, wrong
    # here, where the top beams rarely see over 1.2 m in small rooms, so real
    # walls have no tall evidence and a counter or bathtub took its wall with
    # it (R2V, 400 plans, LSD with the height test: median F1 0.912 with the
    # rule off; plans 2-81, where it was chosen: 0.903 on, 0.916 off).
    corner_gap_m: 0
hough:
  min_length_m: 0.2           # raw Hough segments (default 0.4)
  min_wall_length_m: 0.3      # merged walls (default 0.5)
  columns:
    enabled: false            # a free-standing 0.3-0.8 m stub is a wall here, not a column
lsd:
  # min_wall_length_m stays at its default 0.5: LSD's 0.3-0.5 m pieces were more
  # often fragments than jambs (all 400 plans: median F1 0.893 with 0.3, 0.900 with 0.5)
  columns:
    enabled: false
ransac:
  min_wall_length_m: 0.3      # default 0.5 (also the shortest compact straight stretch fitted as a wall)
