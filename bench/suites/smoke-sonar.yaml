name: smoke-sonar
description: >-
  Sonar-only mapping as the study's Table 5.1: the mrl-arena trials, ideal and with odometry error,
  through sonar-scan into gmapping's sonar preset, beside the odometry baseline fed the same sonar scans
  at the preset's 2.5 cm cells (the registration's inlier band is two of the map's cells: equal cells,
  equal test).
timeout_s: 600
memory_limit_mb: 3000
datasets:
  - {label: mrl-arena-1, log: "sim:mrl-arena:1"}
  - {label: mrl-arena-2, log: "sim:mrl-arena:2"}
  - {label: mrl-arena-3, log: "sim:mrl-arena:3"}
  - {label: mrl-arena-1-odom, log: "sim:mrl-arena:1+odom-systematic+odom-random"}
  - {label: mrl-arena-2-odom, log: "sim:mrl-arena:2+odom-systematic+odom-random"}
  - {label: mrl-arena-3-odom, log: "sim:mrl-arena:3+odom-systematic+odom-random"}
mappers:
  - {name: gmapping, preset: sonar}
  - {name: odometry, params: {map_resolution: 0.025}}
filters:
  - [sonar-scan]
seeds: [0, 1, 2, 3, 4]
metrics: [map, trajectory, cpu]
