name: robustness
description: >-
  Mappers on worlds they were never tuned on: 30 generated worlds (office floors, repeated identical rooms,
  long corridors, loops, clutter, open halls; seeds 100-104, distinct from the seeds the defaults were set
  on), each route driven twice so every place is revisited, a laser rotating over the four models (180 deg /
  512 beams, URG-04LX, UTM-30LX, 360 deg), and three odometry levels (ideal; odom-random at its defaults;
  poor: 1 % / 3 % wheel errors and four times the default noise). Hours on two cores: run by hand.
timeout_s: 1800
memory_limit_mb: 3000
datasets:
  - {label: office-100-ideal, log: "sim:gen-office-100:twice:0@180-512"}
  - {label: office-100-mild, log: "sim:gen-office-100:twice:0@180-512+odom-random"}
  - {label: office-100-poor, log: "sim:gen-office-100:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: office-101-ideal, log: "sim:gen-office-101:twice:0@urg-240"}
  - {label: office-101-mild, log: "sim:gen-office-101:twice:0@urg-240+odom-random"}
  - {label: office-101-poor, log: "sim:gen-office-101:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: office-102-ideal, log: "sim:gen-office-102:twice:0@utm-270"}
  - {label: office-102-mild, log: "sim:gen-office-102:twice:0@utm-270+odom-random"}
  - {label: office-102-poor, log: "sim:gen-office-102:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: office-103-ideal, log: "sim:gen-office-103:twice:0@360"}
  - {label: office-103-mild, log: "sim:gen-office-103:twice:0@360+odom-random"}
  - {label: office-103-poor, log: "sim:gen-office-103:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: office-104-ideal, log: "sim:gen-office-104:twice:0@180-512"}
  - {label: office-104-mild, log: "sim:gen-office-104:twice:0@180-512+odom-random"}
  - {label: office-104-poor, log: "sim:gen-office-104:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: repeated-rooms-100-ideal, log: "sim:gen-repeated-rooms-100:twice:0@urg-240"}
  - {label: repeated-rooms-100-mild, log: "sim:gen-repeated-rooms-100:twice:0@urg-240+odom-random"}
  - {label: repeated-rooms-100-poor, log: "sim:gen-repeated-rooms-100:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: repeated-rooms-101-ideal, log: "sim:gen-repeated-rooms-101:twice:0@utm-270"}
  - {label: repeated-rooms-101-mild, log: "sim:gen-repeated-rooms-101:twice:0@utm-270+odom-random"}
  - {label: repeated-rooms-101-poor, log: "sim:gen-repeated-rooms-101:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: repeated-rooms-102-ideal, log: "sim:gen-repeated-rooms-102:twice:0@360"}
  - {label: repeated-rooms-102-mild, log: "sim:gen-repeated-rooms-102:twice:0@360+odom-random"}
  - {label: repeated-rooms-102-poor, log: "sim:gen-repeated-rooms-102:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: repeated-rooms-103-ideal, log: "sim:gen-repeated-rooms-103:twice:0@180-512"}
  - {label: repeated-rooms-103-mild, log: "sim:gen-repeated-rooms-103:twice:0@180-512+odom-random"}
  - {label: repeated-rooms-103-poor, log: "sim:gen-repeated-rooms-103:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: repeated-rooms-104-ideal, log: "sim:gen-repeated-rooms-104:twice:0@urg-240"}
  - {label: repeated-rooms-104-mild, log: "sim:gen-repeated-rooms-104:twice:0@urg-240+odom-random"}
  - {label: repeated-rooms-104-poor, log: "sim:gen-repeated-rooms-104:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: corridor-100-ideal, log: "sim:gen-corridor-100:twice:0@utm-270"}
  - {label: corridor-100-mild, log: "sim:gen-corridor-100:twice:0@utm-270+odom-random"}
  - {label: corridor-100-poor, log: "sim:gen-corridor-100:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: corridor-101-ideal, log: "sim:gen-corridor-101:twice:0@360"}
  - {label: corridor-101-mild, log: "sim:gen-corridor-101:twice:0@360+odom-random"}
  - {label: corridor-101-poor, log: "sim:gen-corridor-101:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: corridor-102-ideal, log: "sim:gen-corridor-102:twice:0@180-512"}
  - {label: corridor-102-mild, log: "sim:gen-corridor-102:twice:0@180-512+odom-random"}
  - {label: corridor-102-poor, log: "sim:gen-corridor-102:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: corridor-103-ideal, log: "sim:gen-corridor-103:twice:0@urg-240"}
  - {label: corridor-103-mild, log: "sim:gen-corridor-103:twice:0@urg-240+odom-random"}
  - {label: corridor-103-poor, log: "sim:gen-corridor-103:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: corridor-104-ideal, log: "sim:gen-corridor-104:twice:0@utm-270"}
  - {label: corridor-104-mild, log: "sim:gen-corridor-104:twice:0@utm-270+odom-random"}
  - {label: corridor-104-poor, log: "sim:gen-corridor-104:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: loop-100-ideal, log: "sim:gen-loop-100:twice:0@360"}
  - {label: loop-100-mild, log: "sim:gen-loop-100:twice:0@360+odom-random"}
  - {label: loop-100-poor, log: "sim:gen-loop-100:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: loop-101-ideal, log: "sim:gen-loop-101:twice:0@180-512"}
  - {label: loop-101-mild, log: "sim:gen-loop-101:twice:0@180-512+odom-random"}
  - {label: loop-101-poor, log: "sim:gen-loop-101:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: loop-102-ideal, log: "sim:gen-loop-102:twice:0@urg-240"}
  - {label: loop-102-mild, log: "sim:gen-loop-102:twice:0@urg-240+odom-random"}
  - {label: loop-102-poor, log: "sim:gen-loop-102:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: loop-103-ideal, log: "sim:gen-loop-103:twice:0@utm-270"}
  - {label: loop-103-mild, log: "sim:gen-loop-103:twice:0@utm-270+odom-random"}
  - {label: loop-103-poor, log: "sim:gen-loop-103:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: loop-104-ideal, log: "sim:gen-loop-104:twice:0@360"}
  - {label: loop-104-mild, log: "sim:gen-loop-104:twice:0@360+odom-random"}
  - {label: loop-104-poor, log: "sim:gen-loop-104:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: clutter-100-ideal, log: "sim:gen-clutter-100:twice:0@180-512"}
  - {label: clutter-100-mild, log: "sim:gen-clutter-100:twice:0@180-512+odom-random"}
  - {label: clutter-100-poor, log: "sim:gen-clutter-100:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: clutter-101-ideal, log: "sim:gen-clutter-101:twice:0@urg-240"}
  - {label: clutter-101-mild, log: "sim:gen-clutter-101:twice:0@urg-240+odom-random"}
  - {label: clutter-101-poor, log: "sim:gen-clutter-101:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: clutter-102-ideal, log: "sim:gen-clutter-102:twice:0@utm-270"}
  - {label: clutter-102-mild, log: "sim:gen-clutter-102:twice:0@utm-270+odom-random"}
  - {label: clutter-102-poor, log: "sim:gen-clutter-102:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: clutter-103-ideal, log: "sim:gen-clutter-103:twice:0@360"}
  - {label: clutter-103-mild, log: "sim:gen-clutter-103:twice:0@360+odom-random"}
  - {label: clutter-103-poor, log: "sim:gen-clutter-103:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: clutter-104-ideal, log: "sim:gen-clutter-104:twice:0@180-512"}
  - {label: clutter-104-mild, log: "sim:gen-clutter-104:twice:0@180-512+odom-random"}
  - {label: clutter-104-poor, log: "sim:gen-clutter-104:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: hall-100-ideal, log: "sim:gen-hall-100:twice:0@urg-240"}
  - {label: hall-100-mild, log: "sim:gen-hall-100:twice:0@urg-240+odom-random"}
  - {label: hall-100-poor, log: "sim:gen-hall-100:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: hall-101-ideal, log: "sim:gen-hall-101:twice:0@utm-270"}
  - {label: hall-101-mild, log: "sim:gen-hall-101:twice:0@utm-270+odom-random"}
  - {label: hall-101-poor, log: "sim:gen-hall-101:twice:0@utm-270+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: hall-102-ideal, log: "sim:gen-hall-102:twice:0@360"}
  - {label: hall-102-mild, log: "sim:gen-hall-102:twice:0@360+odom-random"}
  - {label: hall-102-poor, log: "sim:gen-hall-102:twice:0@360+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: hall-103-ideal, log: "sim:gen-hall-103:twice:0@180-512"}
  - {label: hall-103-mild, log: "sim:gen-hall-103:twice:0@180-512+odom-random"}
  - {label: hall-103-poor, log: "sim:gen-hall-103:twice:0@180-512+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
  - {label: hall-104-ideal, log: "sim:gen-hall-104:twice:0@urg-240"}
  - {label: hall-104-mild, log: "sim:gen-hall-104:twice:0@urg-240+odom-random"}
  - {label: hall-104-poor, log: "sim:gen-hall-104:twice:0@urg-240+odom-systematic:Ed=1.01,Eb=1.03+odom-random:a1=0.08,a2=0.02,a3=0.02,a4=0.02"}
mappers:
  - {name: hector, params: {use_odometry: true}, label: hector-odom}
  - hector
  - coreslam
  - gmapping
  - karto
  - lago
  - odometry
seeds: [0]
metrics: [map, trajectory, cpu]
