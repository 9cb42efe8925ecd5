# ROS 2 parameter file for the Franka Kitchen simulator:
#   sim_node --ros-args --params-file config/kitchen.yaml
/**/sim_node:
  ros__parameters:
    env: kitchen
    lockstep: false
    rate_hz: 12.5        # the kitchen's control rate (40 × 2 ms physics steps)
    image_width: 84
    image_height: 84
    publish_images: true
    camera: default      # a free view of the whole workspace; or left_cap / right_cap
    fast_render: true    # shadows, reflections and multisampling off
