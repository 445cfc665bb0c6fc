attitude_controller:
  ros__parameters:
    # The laws' gains are declared once, with their shipped values, units, ranges and sources, in each
    # law's gains dataclass (quad_attitude_ctrl/nftsmc.py and baselines.py; plugins: their own packages).
    # `quad laws` lists them all. Set any of them here (`ab.c1` is `c1:` under `ab:`), in a scenario or with
    # --set to override it.
    controller: nftsmc  # the active law: a name `quad laws` lists
    schedule: []  # scheduled changes 'T:name=value', e.g. '5.0:controller=...' (scenario files set these)
    mapping:                        # eqs (9)-(11) limits, not in the paper (raw steps diverge)
      vz_min: -7.848                # -0.8 g: keeps Vz + g > 0
      vz_max: 19.62                 # 2 g
      max_tilt: 0.6                 # [rad], limits |(Vx, Vy)| so u1 keeps m (Vz + g) vertical
      max_tilt_low_thrust: 0.0      # [rad], 0 = off (a fixed limit), else >= max_tilt: the limit may rise to it
                                    #   where Vz + g < g, keeping the horizontal acceleration g tan(max_tilt) of hover
      tilt_reference: gravity       # tilt atan(|Vxy| / g), thrust keeps m (Vz + g) vertical (PX4's decoupled
                                    #   acceleration); "vertical" = eqs (10)-(11) as printed, atan(|Vxy| / (Vz + g)),
                                    #   whose horizontal gain is m / m_true under a mass mismatch
    command_filter:                 # eta_d', eta_d'' of phi_d, theta_d: not stated in the paper
      natural_frequency: 40.0       # [rad/s] (20 diverged in closed loop)
      damping: 0.9
      authority_share: 1.0          # the filters' accelerations within the roll / pitch authority the commanded
                                    #   thrust leaves, less the disturbance estimate (not in the paper: set-points
                                    #   the rotors can follow); 0 = unbounded
    use_observer: true              # compensate the FDO estimate mu1
    allocation: prioritized         # not in the paper: keep the command within the rotor limits (yaw given up
                                    #   first, then thrust) and feed back what was not delivered (anti-windup);
                                    #   "none" = the paper's: the plant clips each rotor and no law knows
