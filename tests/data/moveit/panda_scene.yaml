# A MoveIt PlanningScene (YAML) for the Panda (example-robot-data panda_collision, base at the
# origin) that uses what MotionBenchMaker scenes do not: an object pose composed with its shapes'
# poses, an inline mesh, a mesh file (box.stl, made by generate.py), a plane (a floor), an octomap,
# an object attached to the hand, and an allowed-collision matrix. Lengths in metres.
name: inputs_test
robot_model_name: panda
is_diff: false
robot_state:
  joint_state: {name: [], position: []}
  attached_collision_objects:
    # A 4 x 4 x 6 cm tool held 13 cm below the hand frame, beyond the fingertips.
    - link_name: panda_hand
      touch_links: [panda_hand, panda_leftfinger, panda_rightfinger]
      object:
        header: {frame_id: panda_hand}
        id: tool
        pose: {position: [0, 0, 0.13], orientation: [0, 0, 0, 1]}
        primitives: [{type: box, dimensions: [0.04, 0.04, 0.06]}]
        primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]
        operation: 0
allowed_collision_matrix:
  entry_names: [tool, panda_link6, table, panda_link0]
  entry_values:
    - {enabled: [false, true, false, false]}
    - {enabled: [true, false, false, false]}
    - {enabled: [false, false, false, true]}
    - {enabled: [false, false, true, false]}
world:
  collision_objects:
    # A table turned 0.2 rad about z: its top 4 cm thick, surface at z = 0.25, and one leg.
    - id: table
      header: {frame_id: world}
      pose:
        position: {x: 0.65, y: 0.0, z: 0.23}
        orientation: {x: 0.0, y: 0.0, z: 0.09983341664682815, w: 0.9950041652780258}
      primitives:
        - {type: box, dimensions: [0.6, 1.0, 0.04]}
        - {type: cylinder, dimensions: [0.6, 0.025]}
      primitive_poses:
        - {position: [0, 0, 0], orientation: [0, 0, 0, 1]}
        - {position: [0.25, 0.45, -0.32], orientation: [0, 0, 0, 1]}
      operation: ADD
    # A closed 0.2 m crate as inline triangles (shape_msgs/Mesh), turned 0.4 rad about z.
    - id: crate
      pose: {position: [0.0, -0.5, 0.35], orientation: [0, 0, 0.19866933079506122, 0.9800665778412416]}
      meshes:
        - vertices:
            - {x: -0.1, y: -0.1, z: -0.1}
            - {x: -0.1, y: -0.1, z: 0.1}
            - {x: -0.1, y: 0.1, z: -0.1}
            - {x: -0.1, y: 0.1, z: 0.1}
            - {x: 0.1, y: -0.1, z: -0.1}
            - {x: 0.1, y: -0.1, z: 0.1}
            - {x: 0.1, y: 0.1, z: -0.1}
            - {x: 0.1, y: 0.1, z: 0.1}
          triangles:
            - {vertex_indices: [0, 1, 3]}
            - {vertex_indices: [0, 3, 2]}
            - {vertex_indices: [4, 6, 7]}
            - {vertex_indices: [4, 7, 5]}
            - {vertex_indices: [0, 4, 5]}
            - {vertex_indices: [0, 5, 1]}
            - {vertex_indices: [2, 3, 7]}
            - {vertex_indices: [2, 7, 6]}
            - {vertex_indices: [0, 2, 6]}
            - {vertex_indices: [0, 6, 4]}
            - {vertex_indices: [1, 5, 7]}
            - {vertex_indices: [1, 7, 3]}
      mesh_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]
    # A 0.15 m block from a binary STL file (relative to this file), behind the robot.
    - id: stl_block
      meshes: [{file: box.stl, scale: 1.0}]
      mesh_poses: [{position: [-0.45, 0.3, 0.5], orientation: [0, 0, 0, 1]}]
    # The floor: plane z = 0 of its pose, i.e. the half-space z <= -0.55 is solid.
    - id: floor
      pose: {position: [0, 0, -0.55], orientation: [0, 0, 0, 1]}
      planes: [{coef: [0, 0, 1, 0]}]
      plane_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]
  octomap:
    header: {frame_id: world}
    # The occupied 0.2 m block of generate.py at x 0.35..0.55, y -0.45..-0.25, z 0.75..0.95.
    origin: {position: [0.35, -0.45, 0.75], orientation: [0, 0, 0, 1]}
    octomap:
      header: {frame_id: world}
      binary: true
      id: OcTree
      resolution: 0.05
      data: [0, -64, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0, 3, 0,
             -86, -1, -86, -86, -86, -86, -86, -86, -86, -86]
