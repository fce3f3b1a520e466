"""Object dictionary indices and sub-indices of the KYCT axis drive (named once, here).

CiA 301 communication objects (0x1000-0x1FFF), CiA 402 drive objects (0x6000-0x67FF) and the
documented manufacturer objects (0x2000-0x5FFF). Types, access, defaults and units of each are in
:mod:`dockctl.protocol.od_table` (the source of ``kyct_drive.eds``) and in ``docs/protocol.md``.
Position values are drive counts (see :mod:`dockctl.protocol.scaling`); velocities counts/s;
accelerations counts/s²; times as named.
"""

from __future__ import annotations

# --- CiA 301 communication profile --------------------------------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COB_ID_SYNC = 0x1005
COMMUNICATION_CYCLE_PERIOD = 0x1006  # µs: nominal SYNC cycle during a stream
MANUFACTURER_DEVICE_NAME = 0x1008
MANUFACTURER_HARDWARE_VERSION = 0x1009
MANUFACTURER_SOFTWARE_VERSION = 0x100A
COB_ID_EMCY = 0x1014
CONSUMER_HEARTBEAT_TIME = 0x1016  # sub 1: (node id << 16) | time_ms
PRODUCER_HEARTBEAT_TIME = 0x1017  # ms
IDENTITY = 0x1018
SYNC_COUNTER_OVERFLOW = 0x1019

IDENTITY_VENDOR_ID = 1
IDENTITY_PRODUCT_CODE = 2
IDENTITY_REVISION = 3
IDENTITY_SERIAL = 4

RPDO_COMM_BASE = 0x1400  # RPDOn communication parameter: 0x1400 + n - 1
RPDO_MAP_BASE = 0x1600
TPDO_COMM_BASE = 0x1800
TPDO_MAP_BASE = 0x1A00
PDO_COUNT = 4  # four RPDOs and four TPDOs

# PDO communication record sub-indices (CiA 301 §7.5.2.35/.37)
PDO_COMM_COB_ID = 1
PDO_COMM_TRANSMISSION_TYPE = 2
PDO_COMM_INHIBIT_TIME = 3  # 100 µs units
PDO_COMM_EVENT_TIMER = 5  # ms
PDO_COB_ID_INVALID = 0x8000_0000  # bit 31: PDO does not exist / not valid
PDO_COB_ID_NO_RTR = 0x4000_0000  # bit 30: no RTR allowed

TRANSMISSION_TYPE_EVENT_MANUFACTURER = 0xFF
TRANSMISSION_TYPE_EVENT_PROFILE = 0xFE

# --- CiA 402 drive profile ---------------------------------------------------------------
ABORT_CONNECTION_OPTION_CODE = 0x6007
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
FAULT_REACTION_OPTION_CODE = 0x605E
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL_VALUE = 0x6064
FOLLOWING_ERROR_WINDOW = 0x6065
FOLLOWING_ERROR_TIME_OUT = 0x6066
POSITION_WINDOW = 0x6067
POSITION_WINDOW_TIME = 0x6068
VELOCITY_ACTUAL_VALUE = 0x606C
TARGET_POSITION = 0x607A
HOME_OFFSET = 0x607C
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_PROFILE_VELOCITY = 0x607F
PROFILE_VELOCITY = 0x6081
PROFILE_ACCELERATION = 0x6083
PROFILE_DECELERATION = 0x6084
QUICK_STOP_DECELERATION = 0x6085
POSITION_ENCODER_RESOLUTION = 0x608F
GEAR_RATIO = 0x6091
FEED_CONSTANT = 0x6092
HOMING_METHOD = 0x6098
HOMING_SPEEDS = 0x6099
HOMING_ACCELERATION = 0x609A
INTERPOLATION_SUB_MODE_SELECT = 0x60C0
INTERPOLATION_DATA_RECORD = 0x60C1
INTERPOLATION_TIME_PERIOD = 0x60C2
INTERPOLATION_DATA_CONFIGURATION = 0x60C4
FOLLOWING_ERROR_ACTUAL_VALUE = 0x60F4
DIGITAL_INPUTS = 0x60FD
SUPPORTED_DRIVE_MODES = 0x6502

SOFTWARE_POSITION_LIMIT_MIN = 1
SOFTWARE_POSITION_LIMIT_MAX = 2
POSITION_ENCODER_RESOLUTION_INCREMENTS = 1
POSITION_ENCODER_RESOLUTION_MOTOR_REVOLUTIONS = 2
GEAR_RATIO_MOTOR_REVOLUTIONS = 1
GEAR_RATIO_SHAFT_REVOLUTIONS = 2
FEED_CONSTANT_FEED = 1
FEED_CONSTANT_SHAFT_REVOLUTIONS = 2
HOMING_SPEED_SEARCH_SWITCH = 1  # counts/s, fast search for the switch
HOMING_SPEED_SEARCH_ZERO = 2  # counts/s, slow latch of the switch edge
INTERPOLATION_DATA_POSITION = 1  # 0x60C1:01 position setpoint, counts
INTERPOLATION_TIME_UNITS = 1  # 0x60C2:01 mantissa
INTERPOLATION_TIME_INDEX = 2  # 0x60C2:02 power of ten (seconds)
IP_BUFFER_MAX_SIZE = 1  # 0x60C4:01 maximum buffer size (setpoints), ro
IP_BUFFER_ACTUAL_SIZE = 2  # 0x60C4:02 actual buffer size (setpoints), rw
IP_BUFFER_ORGANIZATION = 3  # 0x60C4:03 0 = FIFO
IP_BUFFER_POSITION = 4  # 0x60C4:04 number of setpoints buffered, ro
IP_BUFFER_RECORD_SIZE = 5  # 0x60C4:05 size of one data record in bytes
IP_BUFFER_CLEAR = 6  # 0x60C4:06 write 0: clear and disable, 1: enable

# 0x60FD digital inputs bits (CiA 402)
DI_NEGATIVE_LIMIT_SWITCH = 1 << 0
DI_POSITIVE_LIMIT_SWITCH = 1 << 1
DI_HOME_SWITCH = 1 << 2

# 0x6502 supported drive modes bits (CiA 402)
SUPPORTS_PROFILE_POSITION = 1 << 0
SUPPORTS_HOMING = 1 << 5
SUPPORTS_INTERPOLATED_POSITION = 1 << 6
KYCT_SUPPORTED_DRIVE_MODES = (
    SUPPORTS_PROFILE_POSITION | SUPPORTS_HOMING | SUPPORTS_INTERPOLATED_POSITION
)

# --- manufacturer objects (documented in docs/protocol.md §Manufacturer objects) ------------
DRIVE_CLOCK = 0x2000  # UNSIGNED32 µs since power-up / reset node, wraps
SETPOINT_TAG = 0x2010  # RECORD mapped in RPDO2 after 0x60C1:01
SETPOINT_TAG_SLOT = 1  # UNSIGNED16 slot index (mod 2^16)
SETPOINT_TAG_FLAGS = 2  # UNSIGNED8, see protocol.pdo.SetpointFlags
DRIVE_PERIOD_COUNTER = 0x2011  # UNSIGNED16, mapped in TPDO1
IP_DIAGNOSTICS = 0x2012  # RECORD, read-only
IP_DIAG_BUFFER_FILL = 1  # UNSIGNED16 setpoints waiting
IP_DIAG_NEXT_SLOT = 2  # UNSIGNED16 slot expected next (mod 2^16)
IP_DIAG_APPLIED_SLOT = 3  # UNSIGNED16 slot applied last (mod 2^16)
IP_DIAG_DISCARDED = 4  # UNSIGNED32 setpoints discarded (not in mode 7 / not enabled)
IP_DIAG_SYNC_ERROR_US = 5  # INTEGER32 last SYNC arrival minus expected, µs
FAULT_INJECTION = 0x2020  # RECORD, virtual drives only
FI_DROP_SETPOINTS = 1  # UNSIGNED8 1: drop every received RPDO2
FI_DELAY_SETPOINTS_MS = 2  # UNSIGNED16 delay every received RPDO2 by this
FI_HEARTBEAT_PAUSED = 3  # UNSIGNED8 1: stop producing heartbeats
FI_STALL = 4  # UNSIGNED8 1: the motor stalls (missed steps) from now on
FI_ENCODER_GLITCH_COUNTS = 5  # INTEGER32 write: one jump of the feedback by this
FI_LIMIT_SWITCH_TRIP = 6  # UNSIGNED8 bit0 negative, bit1 positive switch forced active
FI_MUTE = 7  # UNSIGNED8 1: stop answering anything (restored only by the Python API)
FI_CRASH = 8  # UNSIGNED8 1: the simulator's drive loop crashes (its process must end)
ESTOP_LATCH = 0x2060  # RECORD: the last abort-connection event, kept until the host clears it
ESTOP_LATCH_CAUSE = 1  # UNSIGNED16 EMCY code of the event (0x9000, 0x8130); 0 = none; write 0
ESTOP_LATCH_DETAIL = 2  # UNSIGNED8 the NMT command specifier (0x9000), else 0
ESTOP_LATCH_AGE_MS = 3  # UNSIGNED32 ms since the event by the drive clock (saturates)
ESTOP_LATCH_PRIOR_ERROR = 4  # UNSIGNED16 0x603F when the event came (a fault already latched)
HOMING_TIMEOUT = 0x2040  # UNSIGNED32 ms: homing error 0xFF20 (detail 1) after this; 0 = derived
AXIS_PHYSICS = 0x2030  # RECORD: the simulated mechanics (virtual drives), counts
AP_NEGATIVE_LIMIT_SWITCH_COUNTS = 1  # INTEGER32 switch active at or below
AP_POSITIVE_LIMIT_SWITCH_COUNTS = 2  # INTEGER32 switch active at or above
AP_HOME_SWITCH_COUNTS = 3  # INTEGER32 home switch active at or above (positive switch)
AP_FULL_STEPS_PER_REV = 4  # UNSIGNED16 200 for a 1.8° stepper
AP_MICROSTEPS = 5  # UNSIGNED16 microsteps per full step
AP_MAX_STEP_RATE = 6  # UNSIGNED32 microsteps/s
AP_FEEDBACK_QUANTUM_COUNTS = 7  # UNSIGNED32 feedback resolution (grating 10 µm = 10 counts)
AP_AXIS_KIND = 8  # UNSIGNED8 0 linear, 1 rotary
AP_TRUE_POSITION_COUNTS = 9  # INTEGER32 ro: where the simulated axis really is (ground truth)
HOLDING_BRAKE = 0x2050  # RECORD, read-only: the axis' spring-applied holding brake
HB_FITTED = 1  # UNSIGNED8 1: a holding brake is fitted and wired to the drive's brake output
HB_ENGAGE_TIME_MS = 2  # UNSIGNED16 ms from power stage off to the brake holding
HB_ENGAGED = 3  # UNSIGNED8 1: the brake holds now (statusword bit 14)

# --- identity ------------------------------------------------------------------------------
#: Vendor id "KYCT" in ASCII. Not a CiA-assigned vendor id: this is a simulated device.
KYCT_VENDOR_ID = 0x4B594354
PRODUCT_CODE_LINEAR = 125  # KYCT125 ball-screw linear stage
PRODUCT_CODE_ROTARY = 140  # KYCT140 worm-gear rotary table
REVISION_NUMBER = 0x0001_0000
#: 0x1018:03 per product (protocol.joints.IDENTITY); both firmwares are at revision 1.0.
REVISION_LINEAR = REVISION_NUMBER
REVISION_ROTARY = REVISION_NUMBER
#: 0x1000: CiA 402 (0x0192) with type stepper motor drive (0x04 in bits 16-23).
DEVICE_TYPE_CIA402_STEPPER = 0x0004_0192
