# SR-bias ablation: warehouse-ABC, executive prior from an estimated SR 0.5, TRUE SR 0.2.
extends: warehouse-ABC
name: warehouse-ABC-est0.5-sr0.2
prior: {alpha: 5.0, beta: 5.0}
all_mos: {success_rate: 0.2}
