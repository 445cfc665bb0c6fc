# The live Foxglove bridge (quad_viz.bridge), when started by hand:
#   live_bridge --ros-args --params-file <share>/quad_bringup/config/live_bridge.yaml
# `quad run --live` and `quad replay --live` pass these values themselves (--live-port, --live-rate, --network).
live_bridge:
  ros__parameters:
    address: 127.0.0.1     # this machine only; 0.0.0.0 serves the network (unauthenticated: see README, Security)
    port: 8765             # 0: any free port (the log says which)
    rate_hz: 30.0          # messages per topic and second of simulation time (/diagnostics: all)
    hold: false            # true: no DDS subscription until SIGUSR1 (the bring-up sends it once the plant ticks)
