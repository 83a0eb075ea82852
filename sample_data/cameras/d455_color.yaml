# Intel RealSense D455 colour stream as flown in the paper (1280x720).
# Intrinsics: paper / original code (fx 637.08, fy 636.94, cx 646.66, cy 374.53).
name: d455_color
width: 1280
height: 720
fx: 637.08
fy: 636.94
cx: 646.66
cy: 374.53
distortion: [0.0, 0.0, 0.0, 0.0, 0.0]   # k1 k2 p1 p2 k3 (OpenCV order); D455 colour is rectified
depth_min_m: 0.4
depth_max_m: 6.0
