"""stickslip_mj: piezoelectric stick-slip micro-robots in MuJoCo, steered by navigation functions.

The physics core is in :mod:`stickslip_mj.model` (MJCF through MjSpec), :mod:`stickslip_mj.drive`
(sawtooth waveforms), :mod:`stickslip_mj.sim` (C-speed rollouts) and :mod:`stickslip_mj.loop`
(closed loop); the controllers are in the separate package ``controllers``.
"""
