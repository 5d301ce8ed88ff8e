# The smallest valid scenario: everything else takes its default.
name: minimal
duration: 1.0
controller:
  type: posture_pd
