name: smoke-r32
description: >-
  The SmokeNav layer on the r32 arena (Santos 2014, chapter 5): the clean trial and the three smoke
  trials (smoke sensor with the study's lag and noise), mapped by gmapping, karto and hector alone and
  behind sonar-scan, smokenav and smokenav-prob, over three seeds.
timeout_s: 600
memory_limit_mb: 3000
datasets:
  - {label: r32-clean, log: "sim:r32-arena:clean"}
  - {label: r32-smoke-early, log: "sim:r32-arena:smoke-early"}
  - {label: r32-smoke-late-1, log: "sim:r32-arena:smoke-late-1"}
  - {label: r32-smoke-late-2, log: "sim:r32-arena:smoke-late-2"}
mappers:
  - {name: gmapping, params: {matchEvidence: 0.0}, label: gmapping}  # every scan matched, as the study
  - karto
  - {name: hector, params: {map_levels: 5, map_resolution: 0.025}, label: hector}
filters:
  - []
  - [sonar-scan]
  - [smokenav]
  - [smokenav-prob]
seeds: [0, 1, 2]
metrics: [map, trajectory, cpu]
