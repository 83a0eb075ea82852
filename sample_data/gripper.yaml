# Soft gripper of the soft drone: four foam fingers (front pair, rear pair) molded closed
# along a circular arc, each opened by a tendon on its outer edge wound on a winch.
# Read by `softdrone fly gripper optimize` (FEM, fly/gripper/); body frame FLU, SI units.
finger:
  arc_radius_m: 0.050        # centre-line radius of the molded (closed) arc
  arc_angle_deg: 150.0       # arc from the base (leaving downwards) to the tip
  thickness_m: 0.0316        # paper: square 31.6 mm cross-section
  depth_m: 0.0316            # out-of-plane depth (plane strain), same square section
mesh:
  n_along: 48                # linear triangles: 2 per cell, (48+1) x (6+1) = 343 nodes
  n_thick: 6
material:                    # flexible polyurethane foam (assumed; the paper gives no modulus)
  youngs_modulus_pa: 2.0e+5
  poisson_ratio: 0.3
  density_kg_m3: 150.0
  gravity: false
tendon:
  stiffness_n_m: 5000.0      # braided line, effectively inextensible next to the foam
  via_arc_fractions: [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0]  # base exit ... tip tie
  inset_m: 0.002             # guides 2 mm inside the outer edge
  drum_radius_m: 0.01        # contraction u = winch angle x 10 mm
  tie_width_m: 0.0158        # tied to an anchor plate over the outer half of the tip face
winch:
  min_rad: 0.0
  max_rad: 6.0
placement:                   # finger bases on the gripper plate (drone.yaml gripper: 0.234 m x 0.098 m)
  plate_z_m: -0.085
  base_tilt_deg: 40.0        # wedge mounts: the straight (open) finger points 40 deg outwards
  front: {base_x_m: 0.085, lateral_y_m: [0.049, -0.049]}
  rear: {base_x_m: -0.085, lateral_y_m: [0.049, -0.049]}
cameras:                     # lower faces of the frusta from the mounts in drone.yaml
                             # (fly.gripper.finger.lower_frustum_plane; a test keeps them in sync)
  front:                     # D455 at (0.08, 0, 0) pitched 35 deg down; lower image edge at
    point_m: [0.08, 0.0, 0.0]  # atan((720 - 0.5 - 374.53) / 636.94) = 28.44 deg below the axis
    normal: [-0.894468, 0.0, -0.447132]
  rear:                      # T265 at (-0.08, 0, 0) yawed 180 deg, pitched 35 deg down; usable lower
    point_m: [-0.08, 0.0, 0.0] # half-FOV 35 deg assumed (the fisheye's outer ring is masked)
    normal: [0.939693, 0.0, -0.342020]
objective:
  target_m: [0.0, 0.0, -0.30]  # s: the target below the gripper centre
  fov_eps_m: 0.001           # smooth one-sided penalty width
  fov_margin_m: 0.002        # keep nodes 2 mm clear of the lower faces
  grasp_weight: 1.0e+4       # per m^4
  fov_weight: 1.0e+6         # per m^2
solver:
  gtol_n: 1.0e-8
  max_newton_iter: 80
  max_opt_iter: 60
