"""namo_bt.behaviours."""
