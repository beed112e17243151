# Touchdown probability map for the paper's case study (README, "Outcome probabilities"): amb sweep --config
# config/touchdown_study.yaml. Every setting not given here is the case study's (the schema defaults, the same
# as config/case_study.yaml). The study varies what the paper leaves open or what a real machine cannot know
# to better than the ranges below, SI units:
study:
  axes:
    beta: -180:165:15                 # angle of incidence [deg], the figures' x
    V: [0.1, 0.2, 0.3]                # initial speed [m/s], the figures' y
  vary:
    mu: uniform:0.05:0.3              # friction: from lubricated to the paper's "more likely" dry 0.3
    k_b: lognormal:2e8:0.2            # mount stiffness [N/m], about +-20 % (the paper tries +50 %)
    c_b: lognormal:1e4:0.3            # mount damping [N s/m], about +-30 % (the paper tries x2)
    e: normal:0.2e-3:0.02e-3          # unbalance eccentricity [m], +-10 % (a balance grade is a bound, not a value)
    amb.k_m: lognormal:1.28e-6:0.1    # AMB force coefficient [N m^2/V^2], not in the paper: k_v and k_s +-10 %
    amb.k_f: lognormal:1.28e-9:0.3    # AMB saturation coefficient [m^2/V^2], not in the paper: saturation k_m/k_f ~ 1 kN +-30 %
  samples: 128
  sampler: sobol
  seed: 2026
