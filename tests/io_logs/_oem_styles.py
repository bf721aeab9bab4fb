"""Test DBCs written in the styles of production databases, and their channel maps.

Each style imitates what one OEM family's DBC files do (names, units as spelled there,
byte order, resolutions, sign conventions, multiplexing, sentinels and quality bits),
written for these tests; none is a copy of a production file. The channel maps are the
worked examples of ``docs/io.md`` and are read from there (:func:`doc_map`), so the
documentation is what is tested.

Styles
------
``vw``      little-endian, Vector ``Unit_*`` spellings, magnitude + sign bit for the yaw rate
            and the steering-wheel angle (shared by both front wheels, with a ratio),
            wheel speeds in km/h every 20 ms, quality bits, an unused message with
            overlapping signals (a strict load rejects the file).
``toyota``  big-endian (Motorola), wheel speeds in ``kph`` with an offset, coarse + fine
            steering-wheel angle, the real 10-bit IMU resolutions, an unused ``PCS_HUD``
            with overlapping signals.
``ford``    big-endian, SAE J670 axes, a start-up sentinel ("NoDataExists") on the yaw
            rate, 2-bit quality signals, wheel speeds in rad/s.
``fd_mux``  a 64-byte CAN FD message multiplexing the IMU signals (each every 20 ms),
            units ``m/s²`` and ``°/s``, the steering angle minus a calibration signal of
            another message (an expression), vehicle speed as coarse + fine part in
            ``km/h or MPH`` (stated explicitly in the map), a 29-bit id written without
            the extended bit.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "io.md"

HEADER = """VERSION ""

NS_ :
\tCM_
\tBA_DEF_
\tBA_
\tVAL_

BS_:

BU_: ECU XXX
"""

DBC = {
    "vw": HEADER
    + """
BO_ 257 ESP_02: 8 ECU
 SG_ ESP_02_CRC : 0|8@1+ (1,0) [0|255] "" XXX
 SG_ ESP_QBit_Gierrate : 12|1@1+ (1,0) [0|1] "" XXX
 SG_ ESP_QBit_Laengsbeschl : 13|1@1+ (1,0) [0|1] "" XXX
 SG_ ESP_QBit_Querb : 14|1@1+ (1,0) [0|1] "" XXX
 SG_ ESP_Querbeschleunigung : 16|10@1+ (0.01,-5.11) [-5.11|5.12] "Unit_MeterPerSeconSquar" XXX
 SG_ ESP_Laengsbeschl : 26|10@1+ (0.03125,-16) [-16|15.96875] "Unit_MeterPerSeconSquar" XXX
 SG_ ESP_Gierrate : 40|14@1+ (0.01,0) [0|163.83] "Unit_DegreOfArcPerSecon" XXX
 SG_ ESP_VZ_Gierrate : 54|1@1+ (1,0) [0|1] "" XXX

BO_ 134 LWI_01: 8 ECU
 SG_ LWI_QBit_Lenkradwinkel : 12|1@1+ (1,0) [0|1] "" XXX
 SG_ LWI_Lenkradwinkel : 16|13@1+ (0.1,0) [0|800] "Unit_DegreOfArc" XXX
 SG_ LWI_VZ_Lenkradwinkel : 29|1@1+ (1,0) [0|1] "" XXX

BO_ 178 ESP_19: 8 ECU
 SG_ ESP_VL_Radgeschw_02 : 0|16@1+ (0.0075,0) [0|491.49] "Unit_KiloMeterPerHour" XXX
 SG_ ESP_VR_Radgeschw_02 : 16|16@1+ (0.0075,0) [0|491.49] "Unit_KiloMeterPerHour" XXX
 SG_ ESP_HL_Radgeschw_02 : 32|16@1+ (0.0075,0) [0|491.49] "Unit_KiloMeterPerHour" XXX
 SG_ ESP_HR_Radgeschw_02 : 48|16@1+ (0.0075,0) [0|491.49] "Unit_KiloMeterPerHour" XXX

BO_ 1312 Motor_Unused: 8 ECU
 SG_ Timeout_Bremsenbotschaft : 0|16@1+ (1,0) [0|65535] "" XXX
 SG_ Indiziertes_Istmoment : 8|16@1+ (1,0) [0|65535] "" XXX

CM_ SG_ 257 ESP_Gierrate "Yaw rate magnitude; sign in ESP_VZ_Gierrate (1 = negative, clockwise)";
CM_ SG_ 134 LWI_Lenkradwinkel "Steering-wheel angle magnitude; sign in LWI_VZ_Lenkradwinkel";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 257 20;
BA_ "GenMsgCycleTime" BO_ 134 10;
BA_ "GenMsgCycleTime" BO_ 178 20;
""",
    "toyota": HEADER
    + """
BO_ 170 WHEEL_SPEEDS: 8 XXX
 SG_ WHEEL_SPEED_FR : 7|16@0+ (0.01,-67.67) [0|250] "kph" XXX
 SG_ WHEEL_SPEED_FL : 23|16@0+ (0.01,-67.67) [0|250] "kph" XXX
 SG_ WHEEL_SPEED_RR : 39|16@0+ (0.01,-67.67) [0|250] "kph" XXX
 SG_ WHEEL_SPEED_RL : 55|16@0+ (0.01,-67.67) [0|250] "kph" XXX

BO_ 37 STEER_ANGLE_SENSOR: 8 XXX
 SG_ STEER_ANGLE : 3|12@0- (1.5,0) [-500|500] "deg" XXX
 SG_ STEER_FRACTION : 39|4@0- (0.1,0) [-0.7|0.7] "deg" XXX
 SG_ STEER_RATE : 35|12@0- (1,0) [-2000|2000] "deg/s" XXX

BO_ 36 KINEMATICS: 8 XXX
 SG_ YAW_RATE : 1|10@0+ (0.244,-125) [-125|125] "deg/sec" XXX
 SG_ ACCEL_X : 17|10@0+ (0.03589,-18.375) [-18.375|18.35] "m/s^2" XXX
 SG_ ACCEL_Y : 33|10@0+ (0.03589,-18.375) [-18.375|18.35] "m/s^2" XXX

BO_ 1043 PCS_HUD: 8 XXX
 SG_ PCS_TEMP : 7|8@0+ (1,0) [0|255] "" XXX
 SG_ SET_ME_X10 : 3|8@0+ (1,0) [0|255] "" XXX

BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_ "GenMsgCycleTime" BO_ 170 10;
BA_ "GenMsgCycleTime" BO_ 37 10;
BA_ "GenMsgCycleTime" BO_ 36 10;
""",
    "ford": HEADER
    + """
BO_ 145 Yaw_Data_FD1: 8 XXX
 SG_ VehYaw_W_Actl : 7|16@0+ (0.0002,-6.5) [-6.5|6.5] "rad/s" XXX
 SG_ VehYawWActl_D_Qf : 17|2@0+ (1,0) [0|3] "SED" XXX

BO_ 146 Accel_Data_FD1: 8 XXX
 SG_ VehLatA_Actl : 7|16@0+ (0.01,-50) [-50|50] "m/s^2" XXX
 SG_ VehLongA_Actl : 23|16@0+ (0.01,-50) [-50|50] "m/s^2" XXX
 SG_ VehLatAActl_D_Qf : 33|2@0+ (1,0) [0|3] "SED" XXX

BO_ 118 SteeringPinion_Data: 8 XXX
 SG_ StePinComp_An_Est : 7|15@0+ (0.1,-1600) [-1600|1676.7] "deg" XXX
 SG_ StePinCompAnEst_D_Qf : 17|2@0+ (1,0) [0|3] "SED" XXX

BO_ 1049 WheelSpeed: 8 XXX
 SG_ WhlRr_W_Meas : 7|15@0+ (0.01,0) [0|327.66] "rad/s" XXX
 SG_ WhlRl_W_Meas : 23|15@0+ (0.01,0) [0|327.66] "rad/s" XXX
 SG_ WhlFr_W_Meas : 39|15@0+ (0.01,0) [0|327.66] "rad/s" XXX
 SG_ WhlFl_W_Meas : 55|15@0+ (0.01,0) [0|327.66] "rad/s" XXX

CM_ SG_ 145 VehYaw_W_Actl "SAE J670: positive clockwise seen from above";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_ "GenMsgCycleTime" BO_ 145 10;
BA_ "GenMsgCycleTime" BO_ 146 10;
BA_ "GenMsgCycleTime" BO_ 118 10;
BA_ "GenMsgCycleTime" BO_ 1049 10;
VAL_ 145 VehYaw_W_Actl 65535 "Faulty" 65534 "NoDataExists" ;
VAL_ 145 VehYawWActl_D_Qf 3 "OK" 2 "Degraded" 1 "Faulty" 0 "NotInUse" ;
VAL_ 146 VehLatAActl_D_Qf 3 "OK" 2 "Degraded" 1 "Faulty" 0 "NotInUse" ;
""",
    "fd_mux": HEADER
    + """
BO_ 785 SENSOR_FD: 64 XXX
 SG_ SENS_MUX M : 0|2@1+ (1,0) [0|3] "" XXX
 SG_ LAT_ACCEL m0 : 8|16@1- (0.001,0) [-32|32] "m/s²" XXX
 SG_ LONG_ACCEL m0 : 24|16@1- (0.001,0) [-32|32] "m/s²" XXX
 SG_ YAW_RATE m1 : 8|16@1- (0.01,0) [-300|300] "°/s" XXX
 SG_ SENS_COUNTER : 504|8@1+ (1,0) [0|255] "" XXX

BO_ 902 WHL_SPD11: 8 XXX
 SG_ WHL_SPD_FL : 0|14@1+ (0.03125,0) [0|511.97] "km/h" XXX
 SG_ WHL_SPD_FR : 16|14@1+ (0.03125,0) [0|511.97] "km/h" XXX
 SG_ WHL_SPD_RL : 32|14@1+ (0.03125,0) [0|511.97] "km/h" XXX
 SG_ WHL_SPD_RR : 48|14@1+ (0.03125,0) [0|511.97] "km/h" XXX

BO_ 688 SAS11: 5 XXX
 SG_ SAS_Angle : 0|16@1- (0.1,0) [-3276.8|3276.7] "Deg" XXX

BO_ 417726464 SAS_CAL: 8 XXX
 SG_ SAS_Zero : 0|16@1- (0.1,0) [-100|100] "Deg" XXX

BO_ 1265 CLU11: 4 XXX
 SG_ CF_Clu_Vanz : 0|8@1+ (1,0) [0|255] "km/h or MPH" XXX
 SG_ CF_Clu_VanzDecimal : 8|3@1+ (0.125,0) [0|0.875] "" XXX

CM_ 785 "IMU on CAN FD: mux 0 accelerations, mux 1 yaw rate";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_ "GenMsgCycleTime" BO_ 785 10;
BA_ "GenMsgCycleTime" BO_ 902 10;
BA_ "GenMsgCycleTime" BO_ 688 10;
BA_ "GenMsgCycleTime" BO_ 417726464 100;
BA_ "GenMsgCycleTime" BO_ 1265 20;
""",
}

#: Log format each style is written as.
LOG_SUFFIX = {"vw": ".blf", "toyota": ".asc", "ford": ".blf", "fd_mux": ".blf"}

#: Steering-wheel angle offset of the fd_mux style's calibration signal [deg].
SAS_ZERO_DEG = 2.5

#: Half a DBC step of each mapped column, in SI (the quantisation of each style).
_DEG = 0.017453292519943295


def doc_map(style: str) -> dict:
    """The channel map of ``style`` from ``docs/io.md`` (the TOML block after the
    ``<!-- style: NAME -->`` marker), parsed."""
    text = DOCS.read_text(encoding="utf-8")
    m = re.search(rf"<!-- style: {style} -->\s*```toml\n(.*?)```", text, re.S)
    if m is None:
        raise LookupError(f"docs/io.md has no channel map for style {style!r}")
    return tomllib.loads(m.group(1))


def write_dbc(style: str, folder: Path) -> Path:
    p = folder / f"{style}-style.dbc"
    p.write_text(DBC[style], encoding="utf-8")
    return p
