disturbance_observer:
  ros__parameters:
    torque_source: command          # the paper's g u: the commanded wrench; "telemetry" = the torques of the rotor
                                    #   speeds the plant reports (required with motor lag, plant.rotor.time_constant_s > 0)
    # The observer's gains (fdo.*) are declared once, with their shipped values, units, ranges and sources, in
    # quad_observer/fdo.py (ObserverGains); set any of them here, in a scenario or with --set to override it
    # (`quad laws` lists them).
