"""namo_bt.pricing: what an option costs, from the world model to the estimators' numbers.

- :mod:`~namo_bt.pricing.removal_plan`: the removal plan of one MO (stand, carry, stock place);
- :mod:`~namo_bt.pricing.costs`: the paper's option intervals (eqs. 1-13), the legs and hazards
  of each option;
- :mod:`~namo_bt.pricing.recourse_costs`: NAMOUnc-E's expected time with recourse.

Between ``estimators`` (pure math, below) and ``behaviours`` (the leaves that call it, above).
"""
