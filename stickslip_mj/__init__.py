"""stickslip_mj: piezoelectric stick-slip micro-robots in MuJoCo, steered by navigation functions."""
