"""Orbital geometry in pure numpy: element sets, frames and relative motion.

Below `rmm.risk`: nothing here knows about CDMs, files or configuration. SI units (m, m/s, s,
rad) unless a name says otherwise; arrays broadcast over leading batch axes.
"""
