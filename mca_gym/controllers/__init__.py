"""The MCA's controllers as pure functions of geometry (no gym import).

* ``attraction``: Lyapunov attraction of the offset point P_t, and the report's PID variant;
* ``limit_cycle``: the cw/ccw limit-cycle field, its exact heading rate and the orientation law;
* ``supervisor``: which controller acts, around which obstacle, in which direction.
"""
