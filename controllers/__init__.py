"""Navigation functions and favoured-direction controllers (no MuJoCo here)."""
