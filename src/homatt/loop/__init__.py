"""The closed loop: its parts and the engine that composes them.

``parts`` (what a disturbance, a sensor, a monitor and a stop event are), ``plant``,
``integrators``, ``sensors``, ``disturbances``, ``events``, ``trajectories`` (references),
``tracking_error``, ``tracker`` (one control period), ``engine`` (the compiled loop),
``simulate`` (``solve``, ``simulate_batch``, ``simulate``, ``SaveAt``) and ``results`` (time
responses).  See ``docs/architecture.md``.
"""
