# Calibrated simulator config: the default of every simulated flight (fly sim, fly campaign),
# loaded by fly.sim.config.load_default_sim_config; a flight's --config `sim:` section is merged over it,
# and the resolved config is recorded in every flight's flight.yaml.
# Written by `benchmarks/calibrate_sim.py` (2026-12-17, 16 seeds per surrogate); do not edit the fitted
# values by hand, re-run the script. Sources: "paper" = Ubellacker et al., the magnitudes quoted in
# issue 14 (Fig. 4C-G, Tables S1-S3); "ours" = chosen here, with the reason.
vehicle:
  mass_kg: 1.3                      # issue 7 default (paper's platform ~1.3 kg)
  inertia_kg_m2: [0.005, 0.005, 0.01]
  arm_length_m: 0.225                 # ours: 450 mm class X frame
  rotor_radius_m: 0.127               # ours: 10 inch propellers (ground effect uses it)
  thrust_to_weight: 1.9               # paper: low thrust-to-weight, limited authority (value ours)
  yaw_moment_coeff_m: 0.016
  motor_time_constant_s: 0.025         # first-order rotor lag; RotorS motor model defaults 12.5 ms up / 25 ms down
  drag_linear_n_s_m: 0.4             # ours: rotor drag ~0.3 1/s x m, the order identified for ~1 kg quadrotors (Faessler et al., RA-L 2018)
  drag_quadratic_n_s2_m2: 0.03        # ours: body drag, 0.5 rho Cd A with Cd A ~ 0.05 m^2
  angular_drag_nm_s: 0.002
  ground_effect: true                 # Cheeseman & Bennett (1955): T_IGE / T_OGE = 1 / (1 - (R / 4z)^2)
  ground_effect_max_gain: 1.3
  contact_height_m: 0.12
  actuation_delay_s: 0.01            # ours: autopilot mixer -> ESC command path
controller:                             # geometric adaptive controller (Goodarzi, Lee & Lee 2015), as the paper
  mass_kg: 1.3                      # nominal: the grasped mass is learned by the adaptive term (paper)
  gamma_f: [2.0, 2.0, 8.0]
estimate:
  vio_bias_time_constant_s: 2.0       # ours: VIO velocity error decorrelates in ~2 s
  vio_bias_sigma_m_s: 1.0e-05            # FITTED: VIO drift plan -> grasp 2.118 cm at 0.5 m/s (paper ~2 cm; evo-aligned 0.8402 cm)
  vio_bias_sigma_per_speed: 0.01342      # FITTED: VIO drift plan -> grasp 6.6 cm at 3 m/s (paper ~7 cm; evo-aligned 3.305 cm)
  vio_scale_error_sigma: 0.005          # ours, within the T265 datasheet's < 1 % drift of the distance travelled
  vio_position_noise_m: 0.002
  vio_velocity_noise_m_s: 0.01
  vio_latency_s: 0.015                 # residual after the autopilot's delay compensation (ours)
  mocap_position_noise_m: 0.001        # mm-level motion capture
  mocap_latency_s: 0.005
wind:                                   # first-order Gauss-Markov gusts (Dryden longitudinal spectrum, MIL-F-8785C)
  gust_sigma_m_s: [0.8124, 0.8124, 0.4062]   # FITTED (horizontal; vertical x0.5, MIL-F-8785C low altitude): tracking 5 cm, 0.04509 m/s (paper ~5 cm, ~0.05 m/s)
  gust_time_constant_s: 2.0          # ours: indoor recirculation / outdoor gusts, L / V of a few m at ~1 m/s
detector:                               # oracle keypoints stand in for the shipped detector: MEASURED on its in-flight
                                        # keypoint errors (out/detector_errors_taylor_consensus: 18 flights, 162 keypoint tracks, 15348 detections; fly.sim.detector.fit_detector_errors;
                                        # the flights: `softdrone fly campaign --mode vision --keypoints model`, command in benchmarks/RESULTS.md)
  pixel_sigma_px: 5.127               # MEASURED: white scatter per axis (px at 1280 width)
  keypoint_bias_px: 4.836            # MEASURED: per-flight persistent offset per axis; checks, not fitted: target yaw at the trajectory start 3.432 deg RMS (paper ~6 deg); position max 5.361 cm (paper up to 5 cm), tilt median 6.182 / max 42.83 deg (paper < 10 deg)
  outlier_prob: 0.1358                # MEASURED: detections > 30 px off at the 912 width, as uniform-disc outliers
  dropout_prob: 0.004346                # MEASURED: keypoints in the detector's crop it did not report
  depth_sigma_m: 0.003
  depth_scale_sigma: 0.005           # ours, within the D455 datasheet's < 2 % depth RMS error at 4 m
calibration:                            # provenance (recorded in every flight.yaml; no effect on the simulation)
  script: benchmarks/calibrate_sim.py
  date: '2026-12-17'
  seeds: 16
  fitted: {vio_bias_sigma_m_s: 1.0e-05, vio_bias_sigma_per_speed: 0.01342, gust_sigma_m_s: 0.8124}
  detector_measured: {source: 'out/detector_errors_taylor_consensus', flights: 18, keypoint_tracks: 162, detections: 15348, pixel_sigma_px: 5.127, keypoint_bias_px: 4.836, outlier_prob: 0.1358, dropout_prob: 0.004346}
  paper: {vio_drift_0_5_m_s_m: 0.02, vio_drift_3_m_s_m: 0.07, tracking_position_m: 0.05}
  surrogate: {vio_drift_0_5_m_s_m: 0.02118, vio_drift_3_m_s_m: 0.066, vio_drift_aligned_0_5_m_s_m: 0.008402, vio_drift_aligned_3_m_s_m: 0.03305, tracking_position_m: 0.05, tracking_velocity_m_s: 0.04509, target_yaw_deg: 3.432, target_position_max_m: 0.05361, target_tilt_median_deg: 6.182, target_tilt_max_deg: 42.83}
