schema: softdrone.gripper_states/1
drum_radius_m: 0.01
states:
  closed:
    front_winch_rad: 0.0
    rear_winch_rad: 0.0
    front_contraction_m: 0.0
    rear_contraction_m: 0.0
    objective: -0.6468954245108102
    grasp_area_m4: 6.468954245108102e-05
    fov_m2:
      front: 0.0
      rear: 0.0
    clearance_m:
      front: 0.016319
      rear: 0.005574
    fingertips_body_m:
      front:
      - 0.029597
      - 0.049
      - -0.164124
      rear:
      - -0.029597
      - 0.049
      - -0.164124
    optimiser:
      iterations: 0
      evaluations: 1
      newton_iterations: 0
      converged: true
  observation:
    front_winch_rad: 5.167864
    rear_winch_rad: 3.146756
    front_contraction_m: 0.0516786
    rear_contraction_m: 0.0314676
    objective: -6.926292485036554
    grasp_area_m4: 0.0006999901934238035
    fov_m2:
      front: 4.649520541175479e-09
      rear: 6.895992866030579e-08
    clearance_m:
      front: 0.001809
      rear: 0.001648
    fingertips_body_m:
      front:
      - 0.147333
      - 0.049
      - -0.181825
      rear:
      - -0.097509
      - 0.049
      - -0.198636
    optimiser:
      iterations: 17
      evaluations: 36
      newton_iterations: 289
      converged: true
  pre_grasp:
    front_winch_rad: 6.0
    rear_winch_rad: 3.160852
    front_contraction_m: 0.06
    rear_contraction_m: 0.0316085
    objective: -8.621899352314292
    grasp_area_m4: 0.0008717583353371628
    fov_m2:
      rear: 9.568400105733519e-08
    clearance_m:
      front: -0.017729
      rear: 0.001609
    fingertips_body_m:
      front:
      - 0.162865
      - 0.049
      - -0.167024
      rear:
      - -0.097882
      - 0.049
      - -0.19863
    optimiser:
      iterations: 5
      evaluations: 8
      newton_iterations: 60
      converged: true
provenance:
  generated_by: softdrone fly gripper optimize
  method: 2-D plane-strain FEM, linear triangles, compressible Neo-Hookean, tendon
    as unilateral spring through via points; Newton statics; adjoint gradients; L-BFGS-B
    over winch angles
  created_utc: '2026-12-13T00:17:47Z'
  config_path: sample_data/gripper.yaml
  config_sha256: ad584967fca5b6bf30f8099f52c6d475cbb6400c005dca5fa4952aa935070f24
  mesh_nodes: 343
  seconds: 3.068
  clearance_note: 'clearance_m: smallest distance of the pair''s nodes outside its
    camera''s lower frustum face (> 0: outside)'
  config:
    finger:
      arc_radius_m: 0.05
      arc_angle_deg: 150.0
      thickness_m: 0.0316
      depth_m: 0.0316
    mesh:
      n_along: 48
      n_thick: 6
    material:
      youngs_modulus_pa: 200000.0
      poisson_ratio: 0.3
      density_kg_m3: 150.0
      gravity: false
    tendon:
      stiffness_n_m: 5000.0
      via_arc_fractions:
      - 0.0
      - 0.125
      - 0.25
      - 0.375
      - 0.5
      - 0.625
      - 0.75
      - 0.875
      - 1.0
      inset_m: 0.002
      drum_radius_m: 0.01
      tie_width_m: 0.0158
    winch:
      min_rad: 0.0
      max_rad: 6.0
    placement:
      plate_z_m: -0.085
      base_tilt_deg: 40.0
      front:
        base_x_m: 0.085
        lateral_y_m:
        - 0.049
        - -0.049
      rear:
        base_x_m: -0.085
        lateral_y_m:
        - 0.049
        - -0.049
    cameras:
      front:
        point_m:
        - 0.08
        - 0.0
        - 0.0
        normal:
        - -0.894739
        - 0.0
        - -0.446589
      rear:
        point_m:
        - -0.08
        - 0.0
        - 0.0
        normal:
        - 0.939693
        - 0.0
        - -0.34202
    objective:
      target_m:
      - 0.0
      - 0.0
      - -0.3
      fov_eps_m: 0.001
      fov_margin_m: 0.002
      grasp_weight: 10000.0
      fov_weight: 1000000.0
    solver:
      gtol_n: 1.0e-08
      max_newton_iter: 80
      max_opt_iter: 60
