"""Simulated worlds, robots, laser and odometry, and the bags recorded from them.

`worlds` (arena, stages, random worlds), `geometry` (distances to walls and obstacles), `laser`
(ray casting and the sensor model), `planning` (collision-free smooth loops), `motion` (loops
driven in time), `routes` (which loops the robots drive), `messages` (ROS messages of one
instant), `record` (whole bags), `preview` (a picture of a world and its trajectories).
Nothing here reads a student's code or a solution: the simulator only authors data.
"""
