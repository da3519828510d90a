"""The MCA's controllers as pure functions of geometry (no gym import).

* ``mode``: the one :class:`Mode` enum of the project;
* ``attraction``: Lyapunov attraction of the offset point P_t, and the report's PID variant;
* ``limit_cycle``: the cw/ccw limit-cycle field, its exact heading rate and the orientation law;
* ``supervisor``: which controller acts, around which obstacle, in which direction;
* ``mca``: the supervisor run on observations (odometry and obstacle memory), shared by the
  expert policy and the supervisor task.
"""

from mca_gym.controllers.mode import Mode

__all__ = ["Mode"]
