# SR-bias ablation: warehouse-ABC, executive prior from an estimated SR 0.2, TRUE SR 0.9.
extends: warehouse-ABC
name: warehouse-ABC-est0.2-sr0.9
prior: {alpha: 2.0, beta: 8.0}
all_mos: {success_rate: 0.9}
