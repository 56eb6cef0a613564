"""namo_bt.bench."""
