# Parameter specification of hw_bridge (airgait_common.param_spec); the shipped
# config/hw_bridge.yaml sets only what differs.  Its safety rules are config/safety.yaml.
hw_bridge:
  autostart:
    type: bool
    default_value: true
    description: "Configure and activate at start; false: wait for a lifecycle manager"
    read_only: true
  device:
    type: string
    default_value: fake
    description: Device back-end
    choices: [fake, serial, nidaqmx]
    read_only: true
  rate_hz:
    type: double
    default_value: 1000.0
    description: "Device I/O rate: readings, interlocks, set-point updates (joint_states at it / joint_states_decimation)"
    unit: Hz
    bounds: [10.0, 5000.0]
    read_only: true
  joint_states_decimation:
    type: int
    default_value: 1
    description: "Publish joint_states at every N-th device cycle (1 = every one); every reading is still checked by the interlocks and the set-points still updated every device cycle"
    bounds: [1, 100]
    read_only: true
  safety_config:
    type: string
    default_value: ""
    description: "Safety rules YAML (pressure range, slew, watchdog, soft limits); empty = shipped safety.yaml"
    read_only: true
  calibration_file:
    type: string
    default_value: ""
    description: Calibration YAML; empty = shipped hw_calibration.yaml
    read_only: true
  allow_nominal_calibration:
    type: bool
    default_value: false
    description: "Accept a nominal (unrecorded) calibration with a real device: bench tests only"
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
  diagnostics_rate_hz:
    type: double
    default_value: 2.0
    description: /diagnostics publication rate
    unit: Hz
    bounds: [1.0, 50.0]
    read_only: true
  serial_port:
    type: string
    default_value: /dev/ttyACM0
    description: Serial DAQ port
    read_only: true
  serial_baud:
    type: int
    default_value: 921600
    description: Serial line rate (USB CDC ignores it)
    bounds: [1200, 12000000]
    read_only: true
  serial_timeout_s:
    type: double
    default_value: 0.005
    description: Longest wait for one DAQ reply
    unit: s
    bounds: [0.0005, 0.1]
    read_only: true
  serial_max_errors:
    type: int
    default_value: 3
    description: Lost DAQ exchanges in a row that fail the device
    bounds: [1, 50]
    read_only: true
  nidaqmx_ai_channels:
    type: string
    default_value: "cDAQ1Mod1/ai0,cDAQ1Mod1/ai1"
    description: "NI potentiometer channels: hip,knee"
    read_only: true
  nidaqmx_ao_channels:
    type: string
    default_value: "cDAQ1Mod2/ao0,cDAQ1Mod2/ao1,cDAQ1Mod2/ao2,cDAQ1Mod2/ao3,cDAQ1Mod3/ao0,cDAQ1Mod3/ao1"
    description: "NI regulator channels, conventions.MUSCLES order"
    read_only: true
  nidaqmx_ai_terminal:
    type: string
    default_value: rse
    description: NI input terminal configuration
    choices: [rse, nrse, diff, default]
    read_only: true
  nidaqmx_watchdog_s:
    type: double
    default_value: 0.1
    description: "NI hardware watchdog: AO to 0 V without a write"
    unit: s
    bounds: [0.01, 0.25]
    read_only: true
  nidaqmx_require_watchdog:
    type: bool
    default_value: true
    description: "Refuse an NI device without a watchdog timer (false: bench only)"
    read_only: true
