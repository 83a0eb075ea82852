# Two-liter bottle target (paper: 60 g, 7 keypoints), lying on its side with its
# axis lateral (y), grasped across its body. Frame as medkit.yaml; the cylinder's
# axis is y, so dimensions_m = [diameter, length, diameter].
name: bottle
mass_kg: 0.060            # paper, Materials and Methods
shape: cylinder
dimensions_m: [0.105, 0.31, 0.105]  # approximate (2 l PET bottle)
grasp_axis: [1.0, 0.0, 0.0]
color_rgb: [60, 150, 220]
keypoints:
  - {name: cap,             p_m: [ 0.0000,  0.155, 0.0525]}
  - {name: neck,            p_m: [ 0.0000,  0.105, 0.0525]}
  - {name: shoulder_top,    p_m: [ 0.0000,  0.060, 0.1050]}
  - {name: shoulder_front,  p_m: [ 0.0525,  0.060, 0.0525]}
  - {name: base_top,        p_m: [ 0.0000, -0.155, 0.1050]}
  - {name: base_front,      p_m: [ 0.0525, -0.155, 0.0525]}
  - {name: base_center,     p_m: [ 0.0000, -0.155, 0.0525]}
skeleton:
  - [cap, neck]
  - [neck, shoulder_top]
  - [neck, shoulder_front]
  - [shoulder_top, base_top]
  - [shoulder_front, base_front]
  - [base_top, base_center]
