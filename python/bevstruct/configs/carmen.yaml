# Settings for sparse 2D laser scans (CARMEN logs: 180-361 beams over 180 deg,
# one scan = one 2D frame, flattening skipped). Measured on
# freiburg-101 (every 3rd scan, Hough) -- see BENCHMARKS.md "Real recordings":
#   defaults                                   2 walls, explained 16 %
#   + fov pi + dilation 2                     30 walls, explained 62 %, supported 90 %
#   + confirm 3 hits, 10 misses, 0.4 m        67 walls, explained 78 %, supported 85 %
# Use: bevstruct run LOG.gz --config configs/carmen.yaml --detector hough
bev:
  # 1 degree beams are 9 cm apart at 5 m, i.e. 4-5 px at 2 cm/px: the
  # detectors see dotted lines. Dilating by 2 px (4 cm) joins them; it
  # thickens walls by 8 cm, still under hough.merge.max_thickness_m.
  dilation_px: 2
global_:
  visibility:
    # the scanners see a 180 deg half-plane ahead; with the default 2 pi every
    # wall behind the robot is "expected but missed" and candidates die
    fov_rad: 3.14159
  # fewer beams on each wall per scan: confirm earlier, forgive more misses
  # (glass, people, max-range dropouts)
  confirm_hits: 3
  candidate_max_misses: 10
  min_confirm_length_m: 0.4
