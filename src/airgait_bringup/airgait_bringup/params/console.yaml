# Parameter specification of the console node (airgait_common.param_spec); the shipped
# config/console.yaml sets only what differs.
console:
  executor:
    type: string
    default_value: events
    description: "rclpy executor that spins this node (events: a fraction of the per-message cost of single_threaded at 200 Hz controller_state)"
    choices: [single_threaded, events]
    read_only: true
  host:
    type: string
    default_value: 127.0.0.1
    description: Address the page is served on (other than loopback only with a token)
    read_only: true
  port:
    type: int
    default_value: 8080
    description: "TCP port of the page (0: any free one)"
    bounds: [0, 65535]
    read_only: true
  token:
    type: string
    default_value: ""
    description: "Access token of the page (\"\" only on loopback); the page is opened as http://HOST:PORT/?token=TOKEN"
    read_only: true
  stream_rate_hz:
    type: double
    default_value: 30.0
    description: Live frames sent to the page per second
    unit: Hz
    bounds: [20.0, 60.0]
    read_only: true
  history_s:
    type: double
    default_value: 10.0
    description: Joint history shown (scrolling charts)
    unit: s
    bounds: [2.0, 60.0]
    read_only: true
  metrics_cycles:
    type: double
    default_value: 3.0
    description: Gait cycles of the running RMSE and time shift
    unit: "1"
    bounds: [1.0, 20.0]
    read_only: true
  gait_node:
    type: string
    default_value: gait_reference
    description: gait_reference node name
    read_only: true
  controller_node:
    type: string
    default_value: couple_controller
    description: couple_controller node name
    read_only: true
  plant_node:
    type: string
    default_value: sim_plant
    description: "Node with ~/estop, ~/reset_estop and its /diagnostics (hw_bridge or sim_plant)"
    read_only: true
  trials_dir:
    type: string
    default_value: results/trials
    description: Folder of the recorded trials
    read_only: true
  service_timeout_s:
    type: double
    default_value: 2.0
    description: Longest wait for a node to answer a control
    unit: s
    bounds: [0.1, 30.0]
    read_only: true
  max_clients:
    type: int
    default_value: 4
    description: Live streams served at once
    bounds: [1, 32]
    read_only: true
  client_queue_frames:
    type: int
    default_value: 8
    description: Frames a slow page may fall behind before its oldest are dropped
    bounds: [1, 256]
    read_only: true
  control_rate_per_s:
    type: double
    default_value: 5.0
    description: Sustained control requests per second (the e-stop is never limited)
    unit: 1/s
    bounds: [0.5, 100.0]
    read_only: true
