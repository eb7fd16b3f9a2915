# A maze for the disk robot (configs/robots/disk.yaml: radius 0.2 m, centre in [0, 10] x [0, 10] m).
# Planar scene, axis-aligned walls 0.2 m thick [m]. Four horizontal walls alternate their opening
# between the right (x > 8) and the left (x < 2) end, making a serpentine from the bottom row to the
# top row; four stubs hanging from or standing on the walls force detours inside the rows. The
# narrowest openings are 0.7 m wide (between a stub and the next wall), so the disk passes with
# 0.15 m to spare on each side; a path from (1, 1) to (9, 9) exists.
obstacles:
  - {name: wall_1, type: box, min: [0.0, 1.9], max: [8.0, 2.1]}
  - {name: stub_1, type: box, min: [4.9, 0.8], max: [5.1, 1.9]}
  - {name: wall_2, type: box, min: [2.0, 3.9], max: [10.0, 4.1]}
  - {name: stub_2, type: box, min: [4.9, 4.1], max: [5.1, 5.2]}
  - {name: wall_3, type: box, min: [0.0, 5.9], max: [8.0, 6.1]}
  - {name: stub_3, type: box, min: [6.9, 6.1], max: [7.1, 7.2]}
  - {name: wall_4, type: box, min: [2.0, 7.9], max: [10.0, 8.1]}
  - {name: stub_4, type: box, min: [3.9, 8.8], max: [4.1, 10.0]}
