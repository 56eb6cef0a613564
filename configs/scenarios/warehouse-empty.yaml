# The warehouse with no MOs: the bypass-time data collection drives here (namo-bench collect).
name: warehouse-empty
world: warehouse
description: no MOs; used to record trajectories for the bypass-time model
time_limit: 300.0
prior: {alpha: 7.0, beta: 3.0}
start: {area: south, theta_min: -3.14159, theta_max: 3.14159, clearance: 0.45}
goal: {area: G, clearance: 0.35, tolerance: 0.3}
mos: []
