# sim_plant: the simulated leg, behind the same topics and safety rules as hw_bridge
# (config/safety.yaml).  Every parameter, its default, unit and range is in
# src/airgait_sim/airgait_sim/params/sim_plant.yaml (README, "Parameters"); this file sets
# only what differs.
/**/sim_plant:
  ros__parameters:
    realtime_priority: 30           # SCHED_FIFO, as the hw_bridge it stands in for
