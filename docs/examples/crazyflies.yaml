# An example Crazyswarm2 robot list (crazyflie/config/crazyflies.yaml, fileversion 3): eight
# Crazyflie 2.1 on a 2 x 4 grid, 0.5 m apart, as they stand on the floor before take-off.
# Try it with no drones at all:
#   flockc fly pawn --fit --backend crazyswarm2 --config docs/examples/crazyflies.yaml --dry-run
fileversion: 3

# Flock's own key (Crazyswarm2 ignores it): the room, [x0, y0, z0, x1, y1, z1] in metres, z up,
# the origin on the floor. `--fit` scales shapes into it and the supervisor fences it;
# `--volume` and `--ceiling` override it.
flight_volume: [-2.0, -2.0, 0.0, 2.0, 2.0, 2.5]

robots:
  cf1:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E701
    initial_position: [-0.75, -0.25, 0.0]
    type: cf21
  cf2:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E702
    initial_position: [-0.25, -0.25, 0.0]
    type: cf21
  cf3:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E703
    initial_position: [0.25, -0.25, 0.0]
    type: cf21
  cf4:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E704
    initial_position: [0.75, -0.25, 0.0]
    type: cf21
  cf5:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E705
    initial_position: [-0.75, 0.25, 0.0]
    type: cf21
  cf6:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E706
    initial_position: [-0.25, 0.25, 0.0]
    type: cf21
  cf7:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E707
    initial_position: [0.25, 0.25, 0.0]
    type: cf21
  cf8:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E708
    initial_position: [0.75, 0.25, 0.0]
    type: cf21

robot_types:
  cf21:
    motion_capture:
      enabled: true
      marker: default_single_marker
      dynamics: default
    big_quad: false
    battery:
      voltage_warning: 3.8
      voltage_critical: 3.7

all:
  firmware_logging:
    enabled: false
  firmware_params:
    commander:
      enHighLevel: 1
    stabilizer:
      estimator: 2
      controller: 2
  broadcasts:
    num_repeats: 15
    delay_between_repeats_ms: 1
