# Example parameters for the playback node:
#   ros2 run mpi08_ros playback --ros-args --params-file config/playback.yaml
# (or .venv/bin/mpi08 playback --ros-args --params-file config/playback.yaml)
mpi08_playback:
  ros__parameters:
    take_dir: ""              # take folder or MPI08 database root; "" = the built-in demo take
    take: ""                  # <actor>_<seq>_<take> when take_dir holds several
    orientations: calibrated  # calibrated | global | aligned
    views: [0, 1, 2, 3]       # [] would be every calibrated view
    rate: 1.0
    loop: false
    start_frame: 0
    end_frame: -1             # inclusive; -1 = the last frame
    start_paused: false
    publish_clock: false
    qos_depth: 100
    up_axis: z_up             # z_up (REP-103, default) or y_up (as stored)
    length_unit: auto
    world_frame: mpi08_world
    record: ""                # a path writes the published stream to MCAP
