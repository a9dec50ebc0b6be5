"""Physical constants, SI units."""

MU_EARTH = 3.986004418e14  # m^3/s^2, EGM-96 / WGS-84 GM
OMEGA_EARTH = 7.2921158553e-5  # rad/s, Earth rotation rate (IERS)
R_EARTH = 6378137.0  # m, WGS-84 equatorial radius
