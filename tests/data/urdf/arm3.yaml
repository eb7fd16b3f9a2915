# arm3.urdf with its SRDF: the planning joints are the SRDF group "shoulder" (j1, j2); j3 is held
# at 0.5 rad.
type: urdf
urdf: arm3.urdf
srdf: arm3.srdf
group: shoulder
fixed: {j3: 0.5}
self_collision: true
