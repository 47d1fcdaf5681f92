# coni_tracker controller configuration (coni-tracker-config dump).
# Every key is optional; omitted keys keep these defaults.
variant: full  # ablation switch (Table 5) one of ['full', 'no_ukf', 'no_aw', 'no_comp', 'mpc_only']
preprocess:  # UGV IMU -> platform motion at the G origin (Fig. 2, eq. 2.2).
  lever_arm: [0.3, 0.0, 0.2]  # IMU position r_G in G [m] range [-10.0, 10.0]
  mount_rpy: [0.0, 0.0, 0.0]  # IMU mounting rotation R_G_IMU as roll, pitch, yaw [rad] range [-3.1416, 3.1416]
  alpha_cutoff_hz: 6.0  # first-order cutoff of the gyro derivative (alpha_meas) [Hz] range [0.1, 100.0]
  gyro_bias: [0.0, 0.0, 0.0]  # known gyro bias (IMU frame) [rad/s] range [-1.0, 1.0]
  accel_bias: [0.0, 0.0, 0.0]  # known accel bias (IMU frame) [m/s^2] range [-5.0, 5.0]
  bias_calibration_s: 0.0  # average the gyro over this initial time at rest as bias [s] range [0.0, 60.0]
  max_gap_s: 0.1  # a sample gap longer than this resets the derivative filter [s] range [0.001, 10.0]
  gyro_max: 35.0  # largest plausible gyro reading per axis (a 2000 deg/s IMU saturates at 34.9); larger samples are refused [rad/s] range [0.1, 1000.0]
  accel_max: 160.0  # largest plausible accelerometer reading per axis (16 g); larger samples are refused [m/s^2] range [1.0, 10000.0]
  lever_arm_in: preprocessor  # where lever-arm compensation happens: before the UKF (paper eq. 2.2) or in the UKF measurement model one of ['preprocessor', 'ukf']
ukf:  # Platform UKF over x = [omega, alpha, a_app] (eqs. 2.1-2.11).
  sigma_omega: 0.15  # gyro noise std (5.1.1) [rad/s] range [0.0001, 10.0]
  sigma_alpha: 0.2  # alpha_meas noise std (5.1.1); the filtered derivative of a noisy gyro is noisier than this: see sigma_alpha_auto [rad/s^2] range [0.0001, 100.0]
  sigma_alpha_auto: true  # derive the alpha_meas noise from the gyro noise, the sample rate and the derivative cutoff
  sigma_a: 0.12  # apparent acceleration noise std (5.1.1) [m/s^2] range [0.0001, 10.0]
  use_alpha_meas: true  # alpha_meas row in z (eq. 2.1). It is a function of the gyro history: at the auto std it changes the estimate by <2%, at 0.2 it ruins it; it is needed with lever_arm_in=preprocessor (R cross term)
  update_on_ticks: true  # one filter update per control tick (mpc.dt) on the mean of the measurements since the last one, as the paper's 100 Hz UKF (half the cost at 200 Hz; a_app RMSE 0.240 -> 0.237 m/s^2 on high_dynamic); false: one per measurement. Set it false with lever_arm_in ukf (0.235 -> 0.251 with it)
  nominal_rate_hz: 200.0  # IMU rate the per-step q_* refer to; Q scales with dt [Hz] range [1.0, 5000.0]
  reset_gap_s: 1.0  # a measurement gap longer than this re-initialises the filter [s] range [0.01, 100.0]
  adaptive_noise: true  # rescale R by the gyro / accelerometer noise measured online (second differences)
  noise_tau_s: 2.0  # time constant of the noise estimate [s] range [0.05, 100.0]
  step_gate: 16.3  # a_app innovation (Mahalanobis^2) above which a step is assumed and P_aa opened; 0 disables (chi^2 3 dof: 16.3 = p 0.001) range [0.0, 10000.0]
  q_omega: 0.001  # process std of omega per nominal step, beyond alpha integration [rad/s] range [0.0, 10.0]
  q_alpha: 0.08  # alpha random-walk std per nominal step (tuned: RMSE optimum 0.08-0.10 for 2 rad/s^2 steps and 2 rad/s yaw at 200 Hz) [rad/s^2] range [1e-06, 100.0]
  q_a: 0.08  # a_app random-walk std per nominal step (tuned: optimum 0.06-0.08 for 2.5 m/s^2 steps with 5-200 ms ramps) [m/s^2] range [1e-06, 100.0]
  sp_alpha: 1.0  # sigma-point spread alpha (Merwe); 1 with kappa 0 gives non-negative weights (Wc0 = 2) range [0.001, 1.0]
  sp_beta: 2.0  # sigma-point beta (2 = Gaussian) range [0.0, 10.0]
  sp_kappa: 0.0  # sigma-point kappa range [-9.0, 10.0]
  preview_steps: 2  # N_LA: preview extrapolation (eq. 2.10) [steps] range [0, 50]
  smoothing_tau: 0.02  # first-order smoothing of the preview [s] range [0.0, 1.0]
  gamma_p: 2.0  # c_ukf = 1 / (1 + tr(P) / gamma_p) (eq. 2.11); steady tr(P) is ~0.5 (alpha block), c ~ 0.8 range [1e-06, 1000000.0]
  init_std: [0.5, 0.5, 1.0]  # initial std of omega [rad/s], alpha [rad/s^2], a_app [m/s^2] range [1e-06, 100.0]
scheduling:  # Continuous gain scheduling (eqs. 3.2-3.3, 3.7-3.8, Table 4).
  q_pos:  # One diagonal weight block scheduled between its minimum and maximum (Table 4).
    min: [1800.0, 3500.0, 1800.0]  # range [0.0, 1000000000.0]
    max: [2800.0, 5500.0, 2800.0]  # range [0.0, 1000000000.0]
  q_vel:  # One diagonal weight block scheduled between its minimum and maximum (Table 4).
    min: [150.0, 280.0, 150.0]  # range [0.0, 1000000000.0]
    max: [450.0, 800.0, 450.0]  # range [0.0, 1000000000.0]
  r:  # One diagonal weight block scheduled between its minimum and maximum (Table 4).
    min: [0.003, 0.003, 0.003]  # range [0.0, 1000000000.0]
    max: [0.35, 0.28, 0.42]  # range [0.0, 1000000000.0]
  s_pos:  # One diagonal weight block scheduled between its minimum and maximum (Table 4).
    min: [900.0, 1750.0, 900.0]  # range [0.0, 1000000000.0]
    max: [1400.0, 2750.0, 1400.0]  # range [0.0, 1000000000.0]
  s_vel:  # One diagonal weight block scheduled between its minimum and maximum (Table 4).
    min: [75.0, 140.0, 75.0]  # range [0.0, 1000000000.0]
    max: [225.0, 400.0, 225.0]  # range [0.0, 1000000000.0]
  r_scale: 100.0  # multiplies Table 4 R: its R_min gives a ~800 s^-2 position gain that no quadrotor attitude loop can follow range [0.001, 1000000.0]
  r_interp: geometric  # interpolation of R between min and max (R spans 100x) one of ['linear', 'geometric']
  kappa_omega: 0.5  # eta gain on |omega| (eq. 3.7) [s/rad] range [0.0, 1000.0]
  kappa_alpha: 0.2  # eta gain on |alpha| [s^2/rad] range [0.0, 1000.0]
  kappa_a: 0.2  # eta gain on |a_app - g e3| [s^2/m] range [0.0, 1000.0]
  kappa_p: 0.5  # eta gain on tr(P_ukf) range [0.0, 1000000.0]
  kappa_d: 0.1  # eta gain on sigma_d: relative-measurement noise above nominal (std ratio - 1, measured online) range [0.0, 1000.0]
  kappa_s: 1.0  # eta gain on constraint activity: the fraction of recent steps whose setpoint had to be clipped (1 s average) range [0.0, 1000.0]
  eta_offset: 0.5  # sigmoid centre: eta = sig(s - offset); calm driving gives eta ~ 0.5 (Table 4 mid weights) range [-100.0, 100.0]
  alpha_f: 0.05  # weight low-pass per step (eq. 3.8) range [0.0001, 1.0]
  fixed_eta: 0.5  # eta used when scheduling is off (no_aw) range [0.0, 1.0]
  beta_min: 0.8  # lowest overall compensation gain beta_comp range [0.0, 1.0]
  gamma_cori: 1.0  # Coriolis compensation coefficient (3.3) range [0.0, 1.0]
  gamma_cent: 1.0  # centrifugal compensation coefficient range [0.0, 1.0]
  gamma_eul: 1.0  # Euler compensation coefficient range [0.0, 1.0]
  gamma_app: 1.0  # apparent-acceleration coefficient; applied to a_app - g e3 so that static gravity is always compensated in full range [0.0, 1.0]
vehicle:  # Physical limits of the UAV and the attitude loop of the setpoint mapping.
  thrust_min: 2.0  # lowest collective thrust [m/s^2] range [0.0, 100.0]
  thrust_max: 20.0  # highest collective thrust [m/s^2] range [1.0, 200.0]
  tilt_max: 0.6  # largest thrust tilt from the G z axis [rad] range [0.05, 1.5]
  rate_max_rp: 6.0  # roll/pitch rate limit [rad/s] range [0.1, 50.0]
  rate_max_yaw: 3.0  # yaw rate limit [rad/s] range [0.1, 50.0]
  k_att_rp: 14.0  # roll/pitch attitude error gain [1/s] range [0.1, 200.0]
  k_att_yaw: 4.0  # yaw attitude error gain [1/s] range [0.0, 100.0]
  platform_rate_ff: true  # add R_A_G omega_G to the body rates: what eq. (1.9) needs to hold a relative attitude
  plan_rate_ff: false  # add the rate of the planned thrust direction (from the MPC's first two inputs); off: it differentiates noise (high_dynamic RMSE 2.44 -> 1.93 cm without it)
  accel_lag: 0.0  # time constant of the realised thrust acceleration behind the commanded one (the attitude loop, the autopilot's rate loop and the motors); > 0 adds it to the MPC's state (mpc.py); 0: the command acts at once [s] range [0.0, 1.0]
mpc:  # Linear time-varying MPC over [p, v] in G (section 4, 5.1.2).
  dt: 0.01  # control period and model step [s] range [0.001, 0.1]
  horizon: 60  # prediction horizon Np [steps] range [2, 400]
  control_horizon: 25  # Nc: inputs are held after it [steps] range [1, 400]
  u_delta_max: 12.0  # |u - u_ref| per axis (5.1.2) [m/s^2] range [0.1, 100.0]
  terminal: dare  # terminal weight: discrete LQR (DARE) or Table 4 S one of ['dare', 'table']
  preview: extrapolate  # platform parameters over the horizon: frozen at the N_LA preview or extrapolated with alpha (eq. 2.10) up to preview_time one of ['frozen', 'extrapolate']
  preview_time: 0.2  # extrapolation stops after this time [s] range [0.0, 5.0]
  tighten_gain: 1.0  # input bounds shrink by this x the 1-sigma a_app uncertainty range [0.0, 100.0]
  tighten_max: 3.0  # largest tightening [m/s^2] range [0.0, 50.0]
  platform_timeout: 0.2  # older platform estimates fall back to static gravity [s] range [0.01, 10.0]
  state_timeout: 0.1  # older relative states give a hold setpoint (hover, no rates) [s] range [0.01, 10.0]
  future_skew: 0.5  # a relative state or platform estimate stamped further ahead of the control tick is refused (a clock that is not ours) [s] range [0.0, 10.0]
  position_max: 100.0  # largest plausible relative position |p_G_A| and reference distance; beyond it a relative state or reference is refused [m] range [0.1, 10000.0]
  speed_max: 50.0  # largest plausible relative speed |v_G_A|; beyond it a relative state is refused [m/s] range [0.1, 1000.0]
  latency: 0.0  # setpoint-to-actuation delay to compensate (the link, the autopilot's rate loop and the motors: the mean delay of the body rates' response) on top of the relative state's age, measured from its stamp at every step; the relative state and attitude are predicted over the setpoints in flight (coni_tracker/latency.py). With latency_estimate: the value until the first estimate [s] range [0.0, 0.2]
  latency_estimate: false  # estimate the setpoint-to-actuation delay online from the commanded and the measured body rates (coni_tracker/actuation.py) and cap each attitude gain at 0.4 / its axis's delay (roll/pitch from latency until the first estimate; yaw estimated on its own)
  direct_solve: true  # when the unconstrained optimum (one Cholesky solve) satisfies every constraint it is the QP's exact solution and OSQP is skipped; off: OSQP every step
  prepare_ahead: true  # build each step's QP between steps, from the previous step's platform estimate (omega and the weights; alpha to first order, a_app, d and the state enter fresh): the step itself then only solves. Off: from the newest estimate, in the step
  max_iter: 400  # OSQP iteration limit range [10, 100000]
  eps_abs: 0.0001  # OSQP absolute tolerance range [1e-09, 1.0]
  eps_rel: 0.0001  # OSQP relative tolerance range [1e-09, 1.0]
relative_filter:  # Kalman filter of the measured relative state [p, v] with the MPC's model.
  enabled: true  # filter the relative state (off: use raw measurements)
  q_pos: 0.002  # process std of p per step [m] range [1e-09, 10.0]
  q_vel: 0.03  # process std of v per step [m/s] range [1e-09, 10.0]
  sigma_pos: 0.02  # relative position measurement std [m] range [1e-06, 10.0]
  sigma_vel: 0.05  # relative velocity measurement std [m/s] range [1e-06, 10.0]
  adaptive_noise: true  # rescale R by the noise measured online
  noise_tau_s: 2.0  # time constant of the noise estimate [s] range [0.05, 100.0]
  disturbance: true  # estimate a residual acceleration d (offset-free MPC): model errors, drag, thrust lag
  q_dist: 0.1  # random-walk std of d per step: how fast the residual follows a changing drag on the world velocity when the UGV accelerates [m/s^2] range [1e-09, 10.0]
  d_max: 3.0  # bound on |d| per axis [m/s^2] range [0.0, 50.0]
takeoff:  # Engagement and take-off: what the controller flies before it tracks the reference.
  idle_thrust: 1.0  # thrust of the setpoints sent while the autopilot does not fly them (not OFFBOARD and armed): low, level, no rates [m/s^2] range [0.0, 20.0]
  spool_time: 1.5  # take-off from the ground: the thrust ramps from idle_thrust to hover in this time (and on, up to thrust_max, until lift-off) [s] range [0.1, 20.0]
  liftoff_height: 0.08  # climb above the point of engagement that counts as lift-off [m] range [0.01, 1.0]
  climb_speed: 0.6  # peak speed of the reference from where the MPC takes over to the reference (a minimum-jerk path: climb and hand-over) [m/s] range [0.05, 5.0]
  yaw_rate: 0.6  # rate of the reference yaw from the heading at engagement to the reference yaw [rad/s] range [0.05, 5.0]
