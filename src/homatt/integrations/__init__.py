"""Hosts for homatt's tracker outside its own simulator (``homatt.integrations.mujoco``)."""
