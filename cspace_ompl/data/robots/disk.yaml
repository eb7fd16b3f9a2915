# The seed lesson's disk robot: a disk of radius 0.2 m translating in the square [0, 10] x [0, 10] m.
type: disk
radius: 0.2
bounds: [[0.0, 10.0], [0.0, 10.0]]
