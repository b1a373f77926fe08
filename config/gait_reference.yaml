# gait_reference: the desired hip and knee motion.  Every parameter, its default (the
# paper's 2 s cycle), unit and range is in
# src/airgait_control/airgait_control/params/gait_reference.yaml (README, "Parameters");
# this file sets only what differs.
# Default gait curve: see airgait_control/model/gait.py (hip: 6-harmonic fit to an
# exoskeleton's normal-gait keyframes; knee: fit to the mean knee flexion of
# Schwartz et al. 2008, J. Biomech. 41(8)).
/**/gait_reference:
  ros__parameters:
    realtime_priority: 20           # SCHED_FIFO, below the loop it feeds (read-only)
