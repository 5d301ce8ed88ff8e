# A sweep file (balancectl sweep scenarios/sweeps/sweep_push.yaml): the push recovery map of the
# momentum controller on two feet over the push plane, fx (forward) x fy (towards the left foot),
# 0.1 s on the torso at t = 1 s. Each point is one run with its own log, named by a hash of its
# resolved scenario; a re-run skips the points already done.
scenario: ../max_push_two_feet.yaml   # relative to this file
set:
  - duration=3.0
grid:
  pushes.0.force.0: [0, 50, 100, 150, 200]
  pushes.0.force.1: [0, 50, 100, 150]
plots: [survived, joint_error_norm_max, com_error_max]
x: pushes.0.force.0
y: pushes.0.force.1
# workers: 2                        # default: one per core
# scheduler: tcp://host:8786        # an existing Dask cluster instead of a local one
# out: ../../results/sweep_push     # default: results/<scenario name>/sweep
