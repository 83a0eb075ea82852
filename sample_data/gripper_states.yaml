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
      front: 0.016373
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
    front_winch_rad: 5.172284
    rear_winch_rad: 3.146826
    front_contraction_m: 0.0517228
    rear_contraction_m: 0.0314683
    objective: -6.934819422058803
    grasp_area_m4: 0.0007008556766592971
    fov_m2:
      front: 4.659473036049011e-09
      rear: 6.907787149811918e-08
    clearance_m:
      front: 0.001809
      rear: 0.001648
    fingertips_body_m:
      front:
      - 0.147426
      - 0.049
      - -0.181757
      rear:
      - -0.097511
      - 0.049
      - -0.198636
    optimiser:
      iterations: 16
      evaluations: 71
      newton_iterations: 321
      converged: false
  pre_grasp:
    front_winch_rad: 6.0
    rear_winch_rad: 3.160852
    front_contraction_m: 0.06
    rear_contraction_m: 0.0316085
    objective: -8.621899352315815
    grasp_area_m4: 0.0008717583353375718
    fov_m2:
      rear: 9.568400105990289e-08
    clearance_m:
      front: -0.01762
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
      newton_iterations: 69
      converged: true
provenance:
  generated_by: softdrone fly gripper optimize
  method: 2-D plane-strain FEM, linear triangles, compressible Neo-Hookean, tendon
    as unilateral spring through via points; Newton statics; adjoint gradients; L-BFGS-B
    over winch angles
  created_utc: '2026-12-13T00:21:30Z'
  config_path: sample_data/gripper.yaml
  config_sha256: 88d92340244733ff3788d7e2f35aeea0c4a6bd8538c9de29f3c5f1ecca3f05a9
  mesh_nodes: 343
  seconds: 8.451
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
        - -0.894468
        - 0.0
        - -0.447132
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
