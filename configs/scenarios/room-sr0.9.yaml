# room with the MO's TRUE success rate 0.9 and an unbiased prior (10 trials).
extends: room
name: room-sr0.9
prior: {alpha: 9.0, beta: 1.0}
all_mos: {success_rate: 0.9}
