# The robustness benchmark's split, fixed before any number was looked at.
#
# tune:     the only cells any default, threshold or filter may be chosen on.
# held_out: evaluated only. A choice made while looking at held-out numbers
#           voids them; BENCHMARKS.md says so where it happened.
#
# The held-out half differs from the tuning half in three ways at once:
# other building families, other sensors (three of the six are never seen
# while tuning) and other seeds (layout, mounting, tilt, noise, people).
tune:
  families: [office, garage, corridor]
  sensors: [vlp16, os1-64, laser-2d]
  seeds: [0, 1]
  # the project's own four scenarios (their OS2-64 at 0.7 m), tuning only
  scenarios: [garage, corridor, laboratory, hallway]
  scenario_seeds: [0]
held_out:
  families: [laboratory, apartment, warehouse, hall]
  sensors: [vlp16, hdl32, os1-64, os0-128, livox, laser-2d]
  seeds: [100, 101]
# The real 2D laser logs of ../shared/data/carmen (benchmarks/real_carmen.py),
# split the same way. The carmen preset was first measured on freiburg-101,
# which is why it sits in the tuning half.
real_logs:
  tune: [freiburg-101, aces, csail]
  held_out: [belgioioso, edmonton, orebro, seattle]
# The room benchmark (benchmarks/rooms.py): real r2v apartment plans
# (../shared/data/r2v/plans, sorted; `first` is a 0-based index) walked by a
# simulated sensor, one sensor per plan in turn. Fixed before any room number
# was looked at; the held-out plans and two of its sensors are never tuned on.
rooms:
  tune:
    first: 0
    plans: 40
    sensors: [os2-64, laser-2d]
  held_out:
    first: 200
    plans: 80
    sensors: [os2-32, os2-128, laser-2d]
