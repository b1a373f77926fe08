# Nominal calibration of the AIRGAIT orthosis and its DAQ: datasheet values, NOT recorded
# on an orthosis.  hw_bridge accepts it only with the fake device (or with
# allow_nominal_calibration for a bench test without a patient).  Record the real one with
#   python -m airgait_hw.calibrate --device serial --port /dev/ttyACM0 \
#       --pose-a 0,0 --pose-b 30,60 --out config/hw_calibration_<orthosis>.yaml
# and point hw_bridge's calibration_file at it (procedure: src/airgait_hw/README.md).
nominal: true

# angle_rad = sign * gain_rad_per_v * (volts - offset_v); angles as in
# airgait_control/model/conventions.py (flexion positive, zero at upright standing).
# Single-turn potentiometers, 300 deg electrical travel on a 5 V supply: 1.0472 rad/V,
# mounted at mid-travel (2.5 V) in the zero pose.
potentiometers:
  hip:  {offset_v: 2.5, gain_rad_per_v: 1.0471976, sign: 1}
  knee: {offset_v: 2.5, gain_rad_per_v: 1.0471976, sign: 1}

# Readings at or beyond these are an open wire, a broken wiper or a short: e-stop.
adc:
  rail_low_v: 0.05
  rail_high_v: 4.95

# Electro-pneumatic regulators, 0-10 V command for 0-0.9 MPa (gauge), linear
# (e.g. SMC ITV2050 series); one entry per muscle, conventions.MUSCLES names.
regulators:
  hip_flexor:     {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
  hip_extensor:   {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
  knee_extensor:  {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
  knee_flexor:    {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
  rectus_femoris: {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
  hamstring:      {pressure_min_pa: 0.0, pressure_max_pa: 900000.0, output_min_v: 0.0, output_max_v: 10.0}
