"""Gymnasium env shells: thin compositions of the world, sensors, scenarios and metrics."""

from mca_gym.envs.limit_cycle_env import MCALimitCycleEnv
from mca_gym.envs.supervisor_env import MCALimitCycleSupervisorEnv

__all__ = ["MCALimitCycleEnv", "MCALimitCycleSupervisorEnv"]
