# The seed lesson's planar 2R arm: links of 1.0 m and 0.7 m, zero thickness (segments),
# both joints continuous (the C-space is the torus [-pi, pi)^2).
type: planar_arm
links: [1.0, 0.7]
radius: 0.0
continuous: true
