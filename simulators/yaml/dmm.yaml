# Two virtual digital multimeters, SCPI like a Keysight 34465A, each reading one 0–1 V output
# of the glove box's humidity/temperature transmitter (the real rig: two 34465A, or one per
# output of a two-output transmitter).
#
# Mirrors instruments/multimeter.py string for string. Plain pyvisa-sim can serve the static
# part; the serving layer (simulators/visa_library.py, handlers in simulators/hygrometer.py)
# answers CONF, MEAS? and READ? from the glove box (keys `role`, `transmitter`, `scpi` and
# `dynamic` are ignored by pyvisa-sim's parser). Readings are the 34465A's
# `+4.31234560E-01` format; each takes NPLC power-line cycles (60 Hz) of virtual time.
spec: "1.1"
devices:
  dmm_humidity:
    role: dmm_humidity
    transmitter: {quantity: humidity, at_0v: 0.0, at_1v: 100.0}
    delimiter: ";"
    eom: &eom
      TCPIP INSTR: {q: "\n", r: "\n"}
      TCPIP SOCKET: {q: "\n", r: "\n"}
      USB INSTR: {q: "\n", r: "\n"}
      GPIB INSTR: {q: "\n", r: "\n"}
    error: &error
      error_queue:
        - q: "SYST:ERR?"
          default: '+0,"No error"'
          command_error: '-113,"Undefined header"'
          data_out_of_range: '-222,"Data out of range"'
          illegal_parameter: '-224,"Illegal parameter value"'
          settings_conflict: '-221,"Settings conflict"'
          query_interrupted: '-410,"Query INTERRUPTED"'
    dialogues:
      - q: "*IDN?"
        r: "Keysight Technologies,34465A,SIM0000003,A.03.02-03.15-03.01-00.52-04-01"
      - q: "*OPC?"
        r: "1"
      - q: "*RST"
      - q: "*CLS"
      - q: "READ?"
        r: "+0.00000000E+00"
    properties: &properties
      function:
        default: VOLT
        getter: {q: "FUNC?", r: '"{}"'}
        setter: {q: "FUNC {}", e: illegal_parameter}
        specs: {type: str, valid: [VOLT]}
      range:
        default: 10.0
        getter: {q: "VOLT:RANG?", r: "{:+.8E}"}
        setter: {q: "VOLT:RANG {}", e: illegal_parameter}
        specs: {type: float, valid: [0.1, 1.0, 10.0, 100.0, 1000.0]}
      autorange:
        default: 1
        getter: {q: "VOLT:RANG:AUTO?", r: "{:d}"}
        setter: {q: "VOLT:RANG:AUTO {}", e: illegal_parameter}
        specs: {type: int, valid: [0, 1]}
      nplc:
        default: 10.0
        getter: {q: "VOLT:NPLC?", r: "{:+.8E}"}
        setter: {q: "VOLT:NPLC {}", e: illegal_parameter}
        specs: {type: float, valid: [0.001, 0.002, 0.006, 0.02, 0.06, 0.2, 1.0, 10.0, 100.0]}
    # --- read by simulators/visa_library.py, ignored by pyvisa-sim ---------------------
    scpi: &scpi
      short_forms: {CONFIGURE: CONF, MEASURE: MEAS, VOLTAGE: VOLT, SENSE: SENS, RANGE: RANG,
                    FUNCTION: FUNC, AUTO: AUTO, SYSTEM: SYST, ERROR: ERR}
      implied:
        - ['^SENS:', '']
        - ['^VOLT:DC:', 'VOLT:']
        - ['^FUNC "?VOLT(:DC)?"?$', 'FUNC VOLT']
        - ['^(CONF|MEAS):VOLT:DC', '\1:VOLT']
    dynamic: &dynamic
      - {q: '^\*RST$', handler: reset}
      - {q: '^\*CLS$', handler: clear_status}
      - {q: '^CONF:VOLT(?: (.*))?$', handler: dmm_configure}
      - {q: '^CONF\?$', handler: dmm_configuration}
      - {q: '^MEAS:VOLT\?(?: (.*))?$', handler: dmm_measure}
      - {q: '^READ\?$', handler: dmm_read}
  dmm_temperature:
    role: dmm_temperature
    delimiter: ";"
    eom: *eom
    error: *error
    properties: *properties
    scpi: *scpi
    dynamic: *dynamic
    transmitter: {quantity: temperature, at_0v: -40.0, at_1v: 80.0}
    dialogues:
      - q: "*IDN?"
        r: "Keysight Technologies,34465A,SIM0000004,A.03.02-03.15-03.01-00.52-04-01"
      - q: "*OPC?"
        r: "1"
      - q: "*RST"
      - q: "*CLS"
      - q: "READ?"
        r: "+0.00000000E+00"

resources:
  TCPIP0::sim-dmm-rh.local::inst0::INSTR:
    device: dmm_humidity
  TCPIP0::sim-dmm-t.local::inst0::INSTR:
    device: dmm_temperature
