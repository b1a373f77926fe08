# Parameter specification of gait_reference (airgait_common.param_spec); the shipped
# config/gait_reference.yaml sets only what differs.
gait_reference:
  executor:
    type: string
    default_value: events
    description: rclpy executor that spins this node
    choices: [single_threaded, events]
    read_only: true
  realtime_priority:
    type: int
    default_value: 0
    description: "SCHED_FIFO priority of the process (0 = normal scheduling; needs CAP_SYS_NICE or an rtprio limit, else a log line says it runs without)"
    bounds: [0, 98]
    read_only: true
  cpu_affinity:
    type: string
    default_value: ""
    description: "CPU ids the process runs on, e.g. '1' or '0,1' (empty = any)"
    read_only: true
  stall_trace_s:
    type: double
    default_value: 0.2
    description: "The executor's thread held this long (at least three quarters of it), in one callback or off the CPU, writes every thread's Python stack to the log: where the node was held (0 = off)"
    unit: s
    bounds: [0.0, 10.0]
    read_only: true
  rate_hz:
    type: double
    default_value: 200.0
    description: Publication rate of the reference
    unit: Hz
    bounds: [10.0, 2000.0]
    read_only: true
  period_s:
    type: double
    default_value: 2.0
    description: Gait cycle period (the paper's experiment, 0.70 m/s); changes blend in smoothly
    unit: s
    bounds: [0.5, 20.0]
  amplitude_scale:
    type: double
    default_value: 1.0
    description: Scale of the gait excursion about the standing pose
    unit: "1"
    bounds: [0.0, 1.5]
  ramp_time_s:
    type: double
    default_value: 2.0
    description: Smooth ramp from standing to the full gait
    unit: s
    bounds: [0.1, 60.0]
    read_only: true
  walking:
    type: bool
    default_value: true
    description: Walk (true) or blend back to standing over ramp_time_s (false)
