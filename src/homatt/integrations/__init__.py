"""Hosts for homatt's laws outside its own simulator: ``homatt.integrations.mujoco`` (MuJoCo
stepping the rigid body), ``homatt.integrations.control`` (python-control systems),
``homatt.integrations.basilisk`` (a compiled Basilisk flight-software module; scenarios in
``homatt.integrations.basilisk_runs``) and ``homatt.integrations.c_export`` (the C99 flight
library's parameters)."""
