# warehouse-BC with every MO's TRUE success rate 0.5 and an unbiased prior (10 trials).
extends: warehouse-BC
name: warehouse-BC-sr0.5
prior: {alpha: 5.0, beta: 5.0}
all_mos: {success_rate: 0.5}
