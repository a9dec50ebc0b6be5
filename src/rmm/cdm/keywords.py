"""The keyword table: every CDM keyword, its section, XML container, type, standard unit, flags.

Columns: KEYWORD  PART  GROUP  TYPE  UNIT  FLAGS
  PART   H header, R relative metadata/data, M object metadata, D object data
  GROUP  the XML container it is written in (and the array it feeds: relsv, state, cov, cov9, xyz)
  TYPE   str, float, int, intlist (integers separated by blanks), time, or an enumeration
         name (see ENUMS)
  UNIT   the standard unit ('-' none)
  FLAGS  m = mandatory, 2 = CDM 2.0 keyword, '-' none
Values are SI in the model (factor from units.UNITS), except degrees and percentages which stay as
given.
"""

from __future__ import annotations

from typing import NamedTuple

from rmm.cdm.units import si_factor

_TABLE = """
CREATION_DATE            H header time  -  m
ORIGINATOR               H header str   -  m
MESSAGE_FOR              H header str   -  -
MESSAGE_ID               H header str   -  m
CLASSIFICATION           H header str   -  2
CONJUNCTION_ID           R rel  str     -  2
TCA                      R rel  time    -  m
MISS_DISTANCE            R rel  float   m  m
MAHALANOBIS_DISTANCE     R rel  float   -  2
RELATIVE_SPEED           R rel  float   m/s -
RELATIVE_POSITION_R      R relsv float  m  -
RELATIVE_POSITION_T      R relsv float  m  -
RELATIVE_POSITION_N      R relsv float  m  -
RELATIVE_VELOCITY_R      R relsv float  m/s -
RELATIVE_VELOCITY_T      R relsv float  m/s -
RELATIVE_VELOCITY_N      R relsv float  m/s -
APPROACH_ANGLE           R rel  float   deg 2
START_SCREEN_PERIOD      R rel  time    -  -
STOP_SCREEN_PERIOD       R rel  time    -  -
SCREEN_TYPE              R rel  screen_type - 2
SCREEN_VOLUME_FRAME      R rel  screen_frame - -
SCREEN_VOLUME_SHAPE      R rel  screen_shape - -
SCREEN_VOLUME_RADIUS     R rel  float   m  2
SCREEN_VOLUME_X          R rel  float   m  -
SCREEN_VOLUME_Y          R rel  float   m  -
SCREEN_VOLUME_Z          R rel  float   m  -
SCREEN_ENTRY_TIME        R rel  time    -  -
SCREEN_EXIT_TIME         R rel  time    -  -
SCREEN_PC_THRESHOLD      R rel  float   -  2
COLLISION_PERCENTILE     R rel  intlist -  2
COLLISION_PROBABILITY    R rel  float   -  -
COLLISION_PROBABILITY_METHOD R rel str  -  -
COLLISION_MAX_PROBABILITY R rel float   -  2
COLLISION_MAX_PC_METHOD  R rel  str     -  2
SEFI_COLLISION_PROBABILITY R rel float  -  2
SEFI_COLLISION_PROBABILITY_METHOD R rel str - 2
SEFI_FRAGMENTATION_MODEL R rel  str     -  2
PREVIOUS_MESSAGE_ID      R rel  str     -  2
PREVIOUS_MESSAGE_EPOCH   R rel  time    -  2
NEXT_MESSAGE_EPOCH       R rel  time    -  2
OBJECT                   M meta object  -  m
OBJECT_DESIGNATOR        M meta str     -  m
CATALOG_NAME             M meta str     -  m
OBJECT_NAME              M meta str     -  m
INTERNATIONAL_DESIGNATOR M meta str     -  m
OBJECT_TYPE              M meta object_type - -
OPERATOR_CONTACT_POSITION M meta str    -  -
OPERATOR_ORGANIZATION    M meta str     -  -
OPERATOR_PHONE           M meta str     -  -
OPERATOR_EMAIL           M meta str     -  -
ODM_MSG_LINK             M meta str     -  2
ADM_MSG_LINK             M meta str     -  2
EPHEMERIS_NAME           M meta str     -  m
OBS_BEFORE_NEXT_MESSAGE  M meta str     -  2
COVARIANCE_METHOD        M meta covariance_method - m
COVARIANCE_SOURCE        M meta str     -  2
MANEUVERABLE             M meta maneuverable - m
ORBIT_CENTER             M meta str     -  -
REF_FRAME                M meta ref_frame - m
ALT_COV_TYPE             M meta alt_cov_type - 2
ALT_COV_REF_FRAME        M meta ref_frame - 2
GRAVITY_MODEL            M meta str     -  -
ATMOSPHERIC_MODEL        M meta str     -  -
N_BODY_PERTURBATIONS     M meta str     -  -
SOLAR_RAD_PRESSURE       M meta str     -  -
EARTH_TIDES              M meta str     -  -
INTRACK_THRUST           M meta str     -  -
OD_EPOCH                 D od   time    -  2
TIME_LASTOB_START        D od   time    -  -
TIME_LASTOB_END          D od   time    -  -
RECOMMENDED_OD_SPAN      D od   float   d  -
ACTUAL_OD_SPAN           D od   float   d  -
OBS_AVAILABLE            D od   int     -  -
OBS_USED                 D od   int     -  -
TRACKS_AVAILABLE         D od   int     -  -
TRACKS_USED              D od   int     -  -
RESIDUALS_ACCEPTED       D od   float   %  -
WEIGHTED_RMS             D od   float   -  -
AREA_PC                  D add  float   m**2 -
AREA_PC_MIN              D add  float   m**2 2
AREA_PC_MAX              D add  float   m**2 2
AREA_DRG                 D add  float   m**2 -
AREA_SRP                 D add  float   m**2 -
OEB_PARENT_FRAME         D add  str     -  2
OEB_PARENT_FRAME_EPOCH   D add  time    -  2
OEB_Q1                   D add  float   -  2
OEB_Q2                   D add  float   -  2
OEB_Q3                   D add  float   -  2
OEB_QC                   D add  float   -  2
OEB_MAX                  D add  float   m  2
OEB_INT                  D add  float   m  2
OEB_MIN                  D add  float   m  2
AREA_ALONG_OEB_MAX       D add  float   m**2 2
AREA_ALONG_OEB_INT       D add  float   m**2 2
AREA_ALONG_OEB_MIN       D add  float   m**2 2
RCS                      D add  float   m**2 2
RCS_MIN                  D add  float   m**2 2
RCS_MAX                  D add  float   m**2 2
VM_ABSOLUTE              D add  float   -  2
VM_APPARENT_MIN          D add  float   -  2
VM_APPARENT              D add  float   -  2
VM_APPARENT_MAX          D add  float   -  2
REFLECTANCE              D add  float   -  2
MASS                     D add  float   kg -
HBR                      D add  float   m  2
CD_AREA_OVER_MASS        D add  float   m**2/kg -
CR_AREA_OVER_MASS        D add  float   m**2/kg -
THRUST_ACCELERATION      D add  float   m/s**2 -
SEDR                     D add  float   W/kg -
MIN_DV                   D add  str     -  2
MAX_DV                   D add  str     -  2
LEAD_TIME_REQD_BEFORE_TCA D add float   h  2
APOAPSIS_ALTITUDE        D add  float   km 2
PERIAPSIS_ALTITUDE       D add  float   km 2
INCLINATION              D add  float   deg 2
COV_CONFIDENCE           D add  float   -  2
COV_CONFIDENCE_METHOD    D add  str     -  2
X                        D state float  km m
Y                        D state float  km m
Z                        D state float  km m
X_DOT                    D state float  km/s m
Y_DOT                    D state float  km/s m
Z_DOT                    D state float  km/s m
CSIG3EIGVEC3             D sig3 str     -  2
"""

ENUMS: dict[str, frozenset[str]] = {
    "object": frozenset({"OBJECT1", "OBJECT2"}),
    "object_type": frozenset({"PAYLOAD", "ROCKET BODY", "DEBRIS", "UNKNOWN", "OTHER"}),
    "covariance_method": frozenset({"CALCULATED", "DEFAULT"}),
    "maneuverable": frozenset({"YES", "NO", "N/A"}),
    "ref_frame": frozenset({"EME2000", "GCRF", "ITRF", "ITRF-93", "ITRF-97", "ITRF2000",
                            "ITRF2005", "ITRF2008", "ITRF2014", "ICRF", "TEME", "TOD", "MOD"}),
    "alt_cov_type": frozenset({"XYZ", "CSIG3EIGVEC3"}),
    "screen_type": frozenset({"SHAPE", "PC", "PC_MAX"}),
    "screen_frame": frozenset({"RTN", "TVN"}),
    "screen_shape": frozenset({"ELLIPSOID", "BOX", "SPHERE"}),
}

# Covariance rows, lower triangle row by row. RTN 6x6 (+ rows DRG, SRP, THR to 9x9) and XYZ 6x6.
RTN_AXES = ("R", "T", "N", "RDOT", "TDOT", "NDOT", "DRG", "SRP", "THR")
RTN_ROWS = ("CR", "CT", "CN", "CRDOT", "CTDOT", "CNDOT", "CDRG", "CSRP", "CTHR")
XYZ_AXES = ("X", "Y", "Z", "XDOT", "YDOT", "ZDOT")
XYZ_ROWS = ("CX", "CY", "CZ", "CXDOT", "CYDOT", "CZDOT")
EXTRA_ROWS = ("CDRG", "CSRP", "CTHR")

# units of the 9x9 covariance by (row, column) class: p position, v velocity, d drg, s srp, t thr
_KIND = ["p", "p", "p", "v", "v", "v", "d", "s", "t"]
_COV_UNIT = {
    ("p", "p"): "m**2", ("v", "p"): "m**2/s", ("v", "v"): "m**2/s**2",
    ("d", "p"): "m**3/kg", ("d", "v"): "m**3/(kg*s)", ("d", "d"): "m**4/kg**2",
    ("s", "p"): "m**3/kg", ("s", "v"): "m**3/(kg*s)", ("s", "d"): "m**4/kg**2",
    ("s", "s"): "m**4/kg**2",
    ("t", "p"): "m**2/s**2", ("t", "v"): "m**2/s**3", ("t", "d"): "m**3/(kg*s**2)",
    ("t", "s"): "m**3/(kg*s**2)", ("t", "t"): "m**2/s**4",
}


class Spec(NamedTuple):
    keyword: str
    part: str          # H R M D
    group: str         # XML container / array group
    type: str          # str float int time <enum>
    unit: str | None   # standard unit
    factor: float      # standard unit -> SI
    mandatory: bool
    v2: bool           # CDM 2.0 keyword
    attr: str          # model attribute (snake_case), or the array group for array keys
    index: int         # position in the array (-1 for scalars)


def _cov_specs() -> list[Spec]:
    specs = []
    for i, row in enumerate(RTN_ROWS):
        group = "cov" if i < 6 else "cov9"
        for j in range(i + 1):
            unit = _COV_UNIT[(_KIND[i], _KIND[j])]
            kw = f"{row}_{RTN_AXES[j]}"
            specs.append(Spec(kw, "D", group, "float", unit, 1.0, False, False, group,
                              i * 9 + j))
    for i, row in enumerate(XYZ_ROWS):
        for j in range(i + 1):
            unit = _COV_UNIT[(_KIND[i], _KIND[j])]
            specs.append(Spec(f"{row}_{XYZ_AXES[j]}", "D", "xyz", "float", unit, 1.0, False,
                              True, "xyz", i * 6 + j))
    return specs


def _table_specs() -> list[Spec]:
    specs = []
    state_i = 0
    relsv_i = 0
    for line in _TABLE.strip().splitlines():
        kw, part, group, typ, unit, flags = line.split()
        unit = None if unit == "-" else unit
        index = -1
        attr = kw.lower()
        if group == "state":
            attr, index, state_i = "state", state_i, state_i + 1
        elif group == "relsv":
            attr, index, relsv_i = "relsv", relsv_i, relsv_i + 1
        specs.append(Spec(kw, part, group, typ, unit, si_factor(unit) if unit else 1.0,
                          "m" in flags, "2" in flags, attr, index))
    return specs


SPECS: dict[str, Spec] = {s.keyword: s for s in _table_specs() + _cov_specs()}
VERSION_KEY = "CCSDS_CDM_VERS"

COV_KEYS = [s.keyword for s in SPECS.values() if s.group == "cov"]      # 21 RTN 6x6 keys
XYZ_KEYS = [s.keyword for s in SPECS.values() if s.group == "xyz"]      # 21 XYZ 6x6 keys
ROW_KEYS = {row: [s.keyword for s in SPECS.values() if s.group == "cov9"
                  and s.keyword.startswith(row + "_")] for row in EXTRA_ROWS}
STATE_KEYS = ["X", "Y", "Z", "X_DOT", "Y_DOT", "Z_DOT"]
RELSV_KEYS = ["RELATIVE_POSITION_R", "RELATIVE_POSITION_T", "RELATIVE_POSITION_N",
              "RELATIVE_VELOCITY_R", "RELATIVE_VELOCITY_T", "RELATIVE_VELOCITY_N"]


def scalar_specs(part: str) -> list[Spec]:
    """The keywords of `part` stored as plain model attributes, in the standard's order."""
    return [s for s in SPECS.values() if s.part == part and s.index < 0]


PART_NAMES = {"H": "header", "R": "relative metadata/data", "M": "metadata", "D": "data"}
