# The seed lesson's scene for the planar 2R arm (configs/robots/planar_2r.yaml): two axis-aligned
# boxes in the plane [m]. 2-D coordinates make this a planar scene; the loader lifts each box to a
# 3-D box spanning z in [-10, 10] (PLANAR_HALF_HEIGHT).
#   box above the base:       x in [-0.3, 0.3], y in [ 0.5, 0.8]
#   box on the +x axis:       x in [ 0.6, 1.0], y in [-0.2, 0.1]
# Link 1 (1.0 m) reaches both, so each box blocks a full band of theta1 (about [1.0, 2.1] and
# [-0.33, 0.17] rad); the arm cannot sweep through the first quadrant's boundaries.
obstacles:
  - {name: upper, type: box, min: [-0.3, 0.5], max: [0.3, 0.8]}
  - {name: right, type: box, min: [0.6, -0.2], max: [1.0, 0.1]}
