# warehouse-BC with every MO's TRUE success rate 0.2 and an unbiased prior (10 trials).
extends: warehouse-BC
name: warehouse-BC-sr0.2
prior: {alpha: 2.0, beta: 8.0}
all_mos: {success_rate: 0.2}
