"""Hosts for homatt's tracker outside its own simulator: ``homatt.integrations.mujoco`` (MuJoCo
stepping the rigid body) and ``homatt.integrations.control`` (python-control systems)."""
