position_controller:
  ros__parameters:
    # The laws' gains are declared once, with their shipped values, units, ranges and sources, in each
    # law's gains dataclass (quad_position_ctrl/rbfnnbc.py and baselines.py; plugins: their own packages).
    # `quad laws` lists them all. Set any of them here (`ab.c1` is `c1:` under `ab:`), in a scenario or with
    # --set to override it.
    controller: rbfnnbc  # the active law: a name `quad laws` lists
    schedule: []  # scheduled changes 'T:name=value', e.g. '5.0:controller=...' (scenario files set these)
