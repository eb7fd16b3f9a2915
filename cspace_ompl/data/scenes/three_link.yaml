# Two boxes for the planar 3-link arm (configs/robots/planar_3r.yaml: links 0.8, 0.6, 0.4 m, link
# radius 0.02 m, revolute joints in [-pi, pi]). Planar scene, axis-aligned boxes [m]. Both boxes
# lie beyond link 1's reach (nearest points at 0.95 m and 0.9 m from the base, link 1 + radius =
# 0.82 m), so the arm can swing past them by folding links 2 and 3.
obstacles:
  - {name: right_block, type: box, min: [0.9, 0.3], max: [1.2, 0.7]}
  - {name: top_block, type: box, min: [-0.3, 0.9], max: [0.1, 1.3]}
