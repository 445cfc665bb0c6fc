disturbance_observer:
  ros__parameters:
    torque_source: command          # the paper's g u: the commanded wrench; "telemetry" = the torques of the rotor
                                    #   speeds the plant reports (required with motor lag, plant.rotor.time_constant_s > 0)
    fdo:                            # eq (39) with the signs of (41)
      table_gains: [1.5, 1.4, 2.6]  # (h1, h2, h3) as printed in Table 1
      lipschitz: 24.0               # L = R, Table 1
      gain_order: corrected         # 2.6, 1.4, 1.5 on the 2/3, 1/2, sign terms; "printed" = as listed
