name: study
description: >-
  The SmokeNav study in simulation: mrl-arena and 1r5map with ideal (Stage-like) sensors, the
  mrl-arena trials with the effects of a real robot (odometry errors, range noise, dropouts, mixed
  pixels, latency), and the r32-arena trials, clean and with smoke. At the study's settings (thesis
  section 4.3): every mapper's final map at 0.01 m per cell, Hector with 5 map levels; every world's
  ground truth at 0.01 m. gmapping and coreslam as the study ran them, every scan matched
  (matchEvidence / match_evidence 0: with the ideal trials' perfect wheels our defaults take the odometry),
  coreslam as tinySLAM (odometry_fusion false, latency 0).
timeout_s: 600
memory_limit_mb: 3000
datasets:
  - {label: mrl-arena-1, log: "sim:mrl-arena:1"}
  - {label: mrl-arena-2, log: "sim:mrl-arena:2"}
  - {label: mrl-arena-3, log: "sim:mrl-arena:3"}
  - {label: 1r5map-1, log: "sim:1r5map:1"}
  - {label: 1r5map-2, log: "sim:1r5map:2"}
  - {label: 1r5map-3, log: "sim:1r5map:3"}
  - {label: mrl-arena-1-real, log: "sim:mrl-arena:1+odom-systematic:Ed=1.005,Eb=1.02+odom-random+range-noise+dropout+mixed-pixels+latency"}
  - {label: mrl-arena-2-real, log: "sim:mrl-arena:2+odom-systematic:Ed=1.005,Eb=1.02+odom-random+range-noise+dropout+mixed-pixels+latency"}
  - {label: mrl-arena-3-real, log: "sim:mrl-arena:3+odom-systematic:Ed=1.005,Eb=1.02+odom-random+range-noise+dropout+mixed-pixels+latency"}
  - {label: r32-clean, log: "sim:r32-arena:clean"}
  - {label: r32-smoke-early, log: "sim:r32-arena:smoke-early"}
  - {label: r32-smoke-late-1, log: "sim:r32-arena:smoke-late-1"}
  - {label: r32-smoke-late-2, log: "sim:r32-arena:smoke-late-2"}
mappers:
  - {name: hector, params: {map_levels: 5, map_resolution: 0.01}, label: hector}
  - {name: coreslam, params: {map_resolution: 0.01, match_evidence: 0.0, odometry_fusion: false, latency: 0, draw_order: beam}, label: coreslam}
  - {name: gmapping, params: {delta: 0.01, matchEvidence: 0.0}, label: gmapping}
  - {name: karto, params: {resolution: 0.01}, label: karto}
  - {name: lago, params: {resolution: 0.01}, label: lago}
  - {name: odometry, params: {map_resolution: 0.01}, label: odometry}
seeds: [0, 1, 2]
metrics: [map, trajectory, cpu]
