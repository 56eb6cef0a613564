"""namo_bt.planning."""
