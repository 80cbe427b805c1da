# Monte Carlo robustness of the paper_sim vehicle (Sec. IV-A) under realistic
# sensing and a 10-20% spread of the vehicle: which controller variant holds
# up best on the same sampled trials. Schema: scenarios/README.md ("Monte
# Carlo"); run: servobench mc scenarios/mc_robustness.yaml.
name: mc_robustness
description: >-
  paper_sim vehicle with pixel (0.5-1 px), stereo disparity and estimator
  noise, 10-20 ms camera latency, 1-2% feature dropout; truth mass, inertia,
  rotor time constant +-15-20%, thrust mapping +-1%, start pose scattered;
  a 0.5 m lateral move. Variants: ibvs_mpc N = 10 (default), N = 20, soft
  terminal, ibvs_pid, ibvs_mpc_offset_free.
seed: 1
threads: 1                             # one trial per worker; the Monte Carlo runs trials in parallel
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
# The sensing noise (vehicles[0].camera, estimate_noise) leaves ~1.5 px of feature_rms_px at rest, with single-tick
# spikes to ~4.5 px: settled = below 6 px to the segment end, converged =
# the mean over the last second below 4 px (success_px below).
metrics: {settle_tolerance_px: 6, steady_state_window_s: 1, converged_px: 4}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

# Short, so that many trials are cheap (26 s of flight):
# - acquire: from the scattered start (a few cm, a few degrees: ~10-40 px)
#   back to the 1.3 m goal; 8 s at e^(-0.5 t) is enough for 4 px.
# - y_left_0.5m: a 0.5 m move to the left seen from 1.3 m starts near 270 px
#   per feature (target corners end at u in [829, 991], inside the 1280 px
#   image); 270 e^(-0.5 t) < 4 px needs ~8.5 s plus the tilt transient of
#   known problem 5: 18 s leaves margin for the 1 s steady-state window.
mission:
  - {name: acquire, duration_s: 8, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: y_left_0.5m, duration_s: 18, goal: {distance_m: 1.3, left_m: 0.5, up_m: 0, yaw_deg: 0}}

montecarlo:
  trials: 200
  base_seed: 1                         # trial i: seed 1 + i for the draws below and all noise
  success_px: 4                        # every segment converged below 4 px (written as metrics.converged_px)
  parameters:
    # The truth: 15% on mass and inertia (each axis drawn on its own), 20% on
    # the rotor lag, +-1% on the thrust mapping (the controller believes 1:1).
    - {path: "vehicles[*].body.mass_kg", distribution: uniform, relative: true, low: -0.15, high: 0.15}
    - {path: "vehicles[*].body.inertia_kgm2[*]", distribution: uniform, relative: true, low: -0.15, high: 0.15}
    - {path: "vehicles[*].rotors.time_constant_s", distribution: lognormal, sigma: 0.2, min: 0.005, max: 0.06}
    - {path: "vehicles[*].rotors.thrust_scale", distribution: uniform, low: -0.01, high: 0.01}
    # The start: a few cm and degrees off the first goal.
    - {path: "vehicles[*].initial.goal.distance_m", distribution: uniform, low: -0.05, high: 0.05}
    - {path: "vehicles[*].initial.goal.left_m", distribution: normal, sigma: 0.03, min: -0.1, max: 0.1}
    - {path: "vehicles[*].initial.goal.up_m", distribution: normal, sigma: 0.03, min: -0.1, max: 0.1}
    - {path: "vehicles[*].initial.goal.yaw_deg", distribution: uniform, low: -3, high: 3}
    # The camera: noise levels, latency (whole control periods), dropout.
    - {path: "vehicles[*].camera.pixel_noise_px", distribution: uniform, low: -0.25, high: 0.25}
    - {path: "vehicles[*].camera.disparity_noise_px", distribution: uniform, low: -0.1, high: 0.1}
    - {path: "vehicles[*].camera.latency_ms", distribution: uniform, low: 0, high: 10, step: 10}
    - {path: "vehicles[*].camera.dropout_probability", distribution: uniform, low: -0.005, high: 0.005}

# The same trials for every variant (paired comparison).
variants:
  - name: mpc_n10
    description: the paper's IBVS-MPC as written below (N = 10, riccati terminal)
  - name: mpc_n20
    description: twice the horizon (0.2 s)
    controller: {mpc: {horizon: 20}}
  - name: mpc_soft
    description: terminal cost plus an L1 penalty on the terminal state (soft version of Eq. 29)
    controller: {mpc: {terminal: soft}}
  - name: pid
    description: IBVS velocity tracked by the cascaded PID (integral action on the model error)
    controller: {type: ibvs_pid}
  - name: mpc_offset_free
    description: the paper's MPC with a disturbance estimate (ibvs_mpc_offset_free, docs/architecture.md, "No integral action")
    controller: {type: ibvs_mpc_offset_free}
  - name: ltv_mpc
    description: the LTV MPC with the image dynamics and a field-of-view constraint (ibvs_ltv_mpc, docs/ltv_mpc.md)
    controller: {type: ibvs_ltv_mpc}

vehicles:
  - name: uav0
    target: tag0
    model: quadrotor
    # "starts at an approximate distance to the target of 1.3 m": hovering
    # at the first goal, so `hold` checks that a converged loop stays put.
    # Randomized below (initial.goal.*): starts near, not at, the first goal.
    initial: {goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
    body:
      mass_kg: 1.5
      # The paper's inertia verbatim. 0.098 > 0.034 + 0.046 breaks the
      # triangle inequality no rigid body can break (physics/vehicle.h);
      # Bullet integrates it anyway, and reproducing the paper wins here.
      inertia_kgm2: [0.034, 0.046, 0.098]
      allow_nonphysical_inertia: true
      linear_drag_ns_per_m: 0          # no disturbance
    rotors:
      layout: x
      arm_length_m: 0.25               # a_l, not given by the paper (docs/architecture.md)
      yaw_moment_per_thrust_m: 0.016
      time_constant_s: 0.02
      min_thrust_n: 0
      # (8): 0 <= nu_z <= 4 g m, i.e. m g = 14.715 N per rotor.
      max_thrust_n: 14.715
      thrust_scale: 1.0                # randomized: +-1% force-to-thrust error
      thrust_offset_n: 0
    camera:
      # ZED-like (docs/architecture.md): the paper gives no camera.
      fx_px: 700
      fy_px: 700
      cx_px: 640
      cy_px: 360
      width_px: 1280
      height_px: 720
      distortion: [0, 0, 0, 0, 0]
      mount: {rpy_deg: [0, 0, 0], position_m: [0, 0, 0]}   # forward-looking, at the body origin
      rate_hz: 100
      latency_ms: 10                   # randomized: 10 or 20 ms
      pixel_noise_px: 0.75             # randomized: [0.5, 1.0] px
      disparity_noise_px: 0.2          # randomized: [0.1, 0.3] px (sigma_Z ~ 1 cm at 1.3 m)
      baseline_m: 0.12
      dropout_probability: 0.015       # randomized: [1%, 2%] per feature per frame
    # A flight controller's estimator: small white noise on what the MPC sees.
    estimate_noise: {velocity_mps: 0.01, attitude_deg: 0.2, body_rates_dps: 0.5, specific_force_mps2: 0.05}
    controller:
      type: ibvs_mpc
      # 3 of the 4 points suffice (a 6 x 6 L_s): one dropped feature is not a lost target.
      ibvs: {gain: 0.5, depth: current, min_features: 3}
      # Known problem 3: (19) asks for body rates, (18) for zero attitude;
      # zero rates keep the reference consistent.
      reference: {lever_arm: false, body_rates: zero, max_speed_mps: 0}
      mpc:
        horizon: 10
        # Paper: Q_x eigenvalues in [1, 100], Q_u in [1, 2]: velocity 100,
        # attitude and rates 1; torques 2, thrust 1.
        q_x: [100, 100, 100, 1, 1, 1, 1, 1, 1]
        q_u: [2, 2, 2, 1]
        tilt_limit_deg: 20             # pi/9
        yaw_limit_deg: 20
        min_thrust_n: 0
        max_thrust_to_weight: 4        # nu_z <= 4 g m
        yaw_torque_limit_nm: 0.2
        # Known problem 2: the paper's terminal equality (29) is infeasible
        # for all but tiny velocity errors with N = 10, h = 0.01 s. The
        # cost-only DARE terminal Q_f (26) is what flies; `equality` is
        # there to compare (see the README), with the fallback below.
        terminal: riccati
        max_iterations: 2000
        warm_start: true
        fallback: terminal_cost
      # Belief: the nominal inertia, while the truth's is drawn +-15% (model
      # mismatch). The believed mass and rotors follow the sampled truth
      # (not written): a believed mass off by 15% would leave ~170 px of
      # steady-state error for an MPC without integral action (docs/architecture.md, "No integral action":
      # ~17 px per 1% thrust error), the same for every trial.
      model:
        description: nominal paper_sim inertia
        inertia_kgm2: [0.034, 0.046, 0.098]
