name: real
description: >-
  The shared real logs with their Kümmerle relations (Intel, ACES, MIT CSAIL) and the tinySLAM
  logs (CPU only: no reference). Runs whose log is absent are skipped.
timeout_s: 900
memory_limit_mb: 3000
datasets:
  - intel
  - aces
  - mit-csail
  - tinyslam-exp1
  - tinyslam-exp2
mappers:
  - hector
  - {name: hector, params: {use_odometry: true}, label: hector-odom}
  - coreslam
  - gmapping
  - karto
  - lago
  - odometry
seeds: [0]
metrics: [map, trajectory, relations, cpu]
