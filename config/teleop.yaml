# Default scenario of the teleop workspace, in ROS 2 parameter-file format.
#
# One file drives everything: the side nodes, the channel, the offline simulator `teleop-sim`
# and the LMI tool `teleop-lmi`. Values under `/**` are seen by every node. Every key is declared
# (type, unit, range) in src/teleop_core/teleop_core/schema.py; a value out of range is refused
# at start with a message naming the key, its bound and its value.
#
# Sources: tab:parameters, tab:params2 and tab:gainsets of the paper, and the decisions in
# docs/paper.md where the paper is silent or wrong (marked "decision").
/**:
  ros__parameters:
    gains: baseline                 # preset of tab:gainsets: low | baseline | high
    gain_presets:
      low:      {k: 30.0, a: 2.5}   # k: N m s/rad (k_m = k_s = k I), a: dimensionless
      baseline: {k: 100.0, a: 5.0}
      high:     {k: 300.0, a: 10.0}

    controller:
      sliding_lambda: 5.0           # Lambda_m = Lambda_s = 5 I, 1/s
      lambda: 1.0                   # lambda_m = lambda_s (eq:adapt-theta)
      gamma: 1.0                    # gamma_m = gamma_s (eq:adapt-d)
      psi: 0.5                      # leakage of theta_hat, 1/s
      upsilon: 0.5                  # leakage of d_hat, 1/s
      torque_limit: 200.0           # N m per joint, saturation after eq:control
      theta_hat0: 0.0               # decision: theta_hat(0) = 0
      d_hat0: 0.0                   # decision: d_hat(0) = 0
      accel_filter_tau: 0.005       # s; remote acceleration from the delayed velocity stream
      theta_hat_max: 10.0           # projection bound of theta_hat; measured peak 3.1 (docs/safety.md)
      d_hat_max: 10.0               # N m, projection bound of d_hat; measured peak 4.4

    rbf:
      nodes: 50                     # l = 50 Gaussian nodes
      center_min: -2.0              # centres evenly spaced on [-2, 2], all components equal
      center_max: 2.0
      width: 2.0                    # decision: eta = 2 (not given in the paper)

    channel:
      forward_delay: 0.1            # T_m, s (master -> slave)
      backward_delay: 0.1           # T_s, s (slave -> master)
      impairment:                   # seeded network impairments on top of the delays; all off
        seed: 0                     # with the line and the sample index: each sample's fate
        jitter:
          distribution: uniform     # uniform | normal (truncated to +-bound)
          bound: 0.0                # s; largest |jitter|, 0 = none
          sigma: 0.005              # s; std of 'normal' before truncation
        loss:                       # Gilbert-Elliott; independent loss: p_good_bad 0, good = p
          p_good_bad: 0.0           # per sample, good -> bad
          p_bad_good: 1.0           # per sample, bad -> good (1 / mean burst length)
          good: 0.0                 # loss probability in the good state
          bad: 0.0                  # loss probability in the bad state
        reorder: 0                  # 1: a sample may overtake the one ahead (then dropped)
        profile:                    # piecewise-linear delay offset over scenario time
          times: [0.0]              # s
          offsets: [0.0]            # s, added to both lines' delays
          file: ''                  # or a trace 'time_s, offset_s' per row (replaces the above)

    timing:
      dt: 0.00025                   # s; RK4 step and controller period (4 kHz), see docs/paper.md
      publish_rate: 1000.0          # Hz; joint_states of each side, the samples the channel delays
      reconstruction: interpolate   # between remote samples: interpolate | zoh (docs/sampled_link.md)
      reconstruction_tau: 0.0       # s; filter1/filter2 only

    scenario:
      duration: 25.0                # s
      anchor: common                # decision: one common spring anchor (slave's initial EE)
      gravity: 9.81                 # m/s^2 along -y

    operator:                       # decision: stepwise f_h* along task-space x on the master
      switch_times: [4.0, 8.0, 12.0, 15.0, 18.0, 22.0]          # s
      forces: [0.0, 5.0, -5.0, 10.0, 0.0, -10.0, 0.0]           # N, before/after each switch

    environment:
      force: [0.0, 0.0]             # f_e* = 0, N

    safety:                         # what an incoming sample may be, and the link-loss hold
      position_min: [-6.3, -6.3]    # rad per joint; samples outside are refused (one turn)
      position_max: [6.3, 6.3]
      velocity_limit: 50.0          # rad/s
      force_limit: 200.0            # N; the scenario's operator force stays within 10 N
      future_tolerance: 0.05        # s a sample may be stamped ahead of the receiver's clock
      remote_timeout: 0.05          # s beyond the delay before a side holds (50 samples at 1 kHz)
      state_timeout: 0.05           # s without a driver measurement before zero effort
      hold_damping: 5.0             # N m s/rad
      ramp_time: 0.2                # s into and out of the hold

    lmi:
      min_decay_rate: 0.1           # 1/s; certified when the LMI proves at least this rate

    driver:                         # --arm driver: the driver's rate is timing.publish_rate
      latency: 0.0005               # s from a measurement to its command acting, net of the prediction

    master:
      arm:
        link_masses: [1.5, 1.0]     # m_m1, m_m2, kg
        link_lengths: [0.6, 0.4]    # l_m1, l_m2, m
      impedance:                    # operator: M_h, B_h, K_h
        mass: 0.1                   # kg
        damping: 10.0               # N s/m
        stiffness: 1000.0           # N/m
      friction:
        viscous: [1.0, 2.0]         # f_d1, f_d2
        coulomb: [3.0, 2.0]         # k1, k2
      disturbance:
        gain: 0.1                   # f_m = 0.1 [q1 q1d sin t, q2 q2d sin t]
      initial:
        position: [1.2566370614359172, 0.6283185307179586]      # [0.4 pi, 0.2 pi] rad
        velocity: [0.0, 0.0]

    slave:
      arm:
        link_masses: [1.5, 1.0]     # m_s1, m_s2, kg
        link_lengths: [0.6, 0.4]    # l_s1, l_s2, m
      impedance:                    # environment: M_e, B_e, K_e
        mass: 0.1
        damping: 10.0
        stiffness: 1000.0
      friction:
        viscous: [3.0, 3.0]         # f_d3, f_d4
        coulomb: [4.0, 6.0]         # k3, k4
      disturbance:
        gain: 0.1
      initial:
        position: [0.7853981633974483, 0.3141592653589793]      # [0.25 pi, 0.1 pi] rad
        velocity: [0.0, 0.0]

# ---- Node-only settings (declared in src/teleop_runtime/teleop_runtime/node_schema.py) ----------
# The values below are the defaults; a section may be left out. teleop-launch passes arm,
# start_time_ns, stats_file and bag itself. Topic names are relative (resolved in the node's
# namespace, the root by default).
/master:
  ros__parameters:
    arm: sim                        # sim: built-in arm model | driver: external arm over topics
    loop_rate: 250.0                # Hz; loop thread wake-up (arm and controller step at timing.dt)
    controller_state_rate: 50.0     # Hz
    qos:
      reliability: reliable         # reliable | best_effort (all data topics)
      depth: 1000                   # keep-last history, messages
/slave:
  ros__parameters:
    arm: sim
    loop_rate: 250.0
    controller_state_rate: 50.0
/channel:
  ros__parameters:
    delivery_lead: 0.0003           # s; published this much before stamp + T (one DDS hop)
    input_poll_period: 0.001        # s; longest time between two takes of the input samples
    delivery_threads: 2             # pinned one per CPU; the first awake delivers (1 = unpinned)
/recorder:
  ros__parameters:
    take_rate: 100.0                # Hz; arrived messages taken and written in batches
/operator:
  ros__parameters:
    publish_rate: 100.0             # Hz; master/operator_force
    frame_id: master_base
