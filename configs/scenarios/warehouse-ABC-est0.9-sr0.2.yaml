# SR-bias ablation: warehouse-ABC, executive prior from an estimated SR 0.9, TRUE SR 0.2.
extends: warehouse-ABC
name: warehouse-ABC-est0.9-sr0.2
prior: {alpha: 9.0, beta: 1.0}
all_mos: {success_rate: 0.2}
