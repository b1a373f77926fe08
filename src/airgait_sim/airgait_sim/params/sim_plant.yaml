# Parameter specification of sim_plant (airgait_common.param_spec); the shipped
# config/sim_plant.yaml sets only what differs.  Its safety rules are config/safety.yaml.
sim_plant:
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
  model_config:
    type: string
    default_value: ""
    description: "Model YAML (leg, geometry); empty = default"
    read_only: true
  sim_config:
    type: string
    default_value: ""
    description: Plant physics YAML; empty = shipped default
    read_only: true
  subject:
    type: string
    default_value: ""
    description: "A person in the orthosis: a subject of subjects_config by name (its body, passive joints, reflexes, effort and the treadmill, which follow gait_reference); empty = the empty orthosis"
    read_only: true
  subjects_config:
    type: string
    default_value: ""
    description: Subjects YAML; empty = shipped subjects.yaml
    read_only: true
  seed:
    type: int
    default_value: -1
    description: "Sensor-noise seed (-1: the sim config's seed)"
    bounds: [-1, 2147483647]
    read_only: true
  publish_rate_hz:
    type: double
    default_value: 1000.0
    description: "Tick rate of the simulated device: set-point updates, interlock checks, plant steps due (joint_states at it / joint_states_decimation)"
    unit: Hz
    bounds: [10.0, 2000.0]
    read_only: true
  joint_states_decimation:
    type: int
    default_value: 1
    description: "Publish joint_states at every N-th tick (1 = every one); every tick still steps the plant, updates the set-points and checks the reading"
    bounds: [1, 100]
    read_only: true
  initial_hip_rad:
    type: double
    default_value: 0.0
    description: Initial hip angle
    unit: rad
    bounds: [-0.35, 0.79]
    read_only: true
  initial_knee_rad:
    type: double
    default_value: 0.0
    description: Initial knee angle
    unit: rad
    bounds: [0.0, 1.58]
    read_only: true
  safety_config:
    type: string
    default_value: ""
    description: Safety rules YAML; empty = shipped safety.yaml (the rules hw_bridge applies)
    read_only: true
  calibration_file:
    type: string
    default_value: ""
    description: Calibration YAML for the ADC-rail check; empty = shipped hw_calibration.yaml
    read_only: true
  diagnostics_rate_hz:
    type: double
    default_value: 2.0
    description: /diagnostics publication rate
    unit: Hz
    bounds: [0.5, 50.0]
    read_only: true
