"""McKinley's closed-form trade space (McKinley eqs. 5–14).

Assumptions (McKinley, "Maneuver trade space"): near-circular orbit, small Δv (ΔSMA ≪ radius),
in-track Δv only, high relative speed (linear relative motion during the encounter).  The in-track
drift is the secular term of the CW in-track solution only (McKinley eqs. 5, 7: the periodic term
4ẏ0/ω·sin ωt is dropped), so the model is good for phasing times of many orbits.

Units: SI throughout.  McKinley quotes Table 2's inputs as β = 2.23e-8 and ρ = 1.84e-8 "kg/km³";
eq. 13 is dimensionally a longitude error [rad] when β [m²/kg], ρ [kg/m³], V [m/s], ω_e [rad/s],
t [s] (β·ρ·V is a rate [1/s]).  Here the ground-track error is the longitude error expressed as an
equatorial ground distance, Δλ [m] = R_E·Δλ [rad], so the inputs are: initial error [m], initial
error rate [m/s], β = C_D·A/m [m²/kg], ρ [kg/m³].  With Table 2's initial error −3.2 km and rate
−0.02 km/day, β = 0.0223 m²/kg (= 2.23e-8 km²/kg) and ρ = 1.84e-14 kg/m³ this gives −4.2, −8.7,
−24 km for 0.010, 0.025, 0.050 m/s against the paper's analytic −4.1, −8.0, −21.7 km (its density
unit cannot be read literally: 1.84e-8 kg/km³ = 1.84e-17 kg/m³ would make the drag term 1000×
smaller than its table implies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmm.constants import OMEGA_EARTH, R_EARTH


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


@dataclass
class TradeSpace:
    """Arrays (m,n): row = phasing time T (m,), column = Δv (n,)."""

    dv_mps: np.ndarray
    phasing_s: np.ndarray
    miss_vector_m: np.ndarray  # (m,n,3) inertial, debris − asset at the new TCA (McKinley eq. 12)
    miss_distance_m: np.ndarray  # |eq. 12|
    tca_shift_s: np.ndarray  # McKinley eq. 11
    intrack_shift_m: np.ndarray  # McKinley eq. 5: ΔI = −3·Δv·T


def post_maneuver_state(r_a, v_a, dv, phasing):
    """McKinley eq. 8: the asset at the original TCA after an in-track Δv a time T before it.

        ⁺V_a = V_a + Δv·V̂_a,     ⁺R_a = R_a − 3·Δv·T·⁺V̂_a

    The printed equation multiplies by the new velocity *vector* ⁺V_a, which would give m²/s; the
    text says the shift "will have a magnitude defined by Equation 5 and will be applied in the
    direction of the new velocity vector", so the unit vector ⁺V̂_a is used (= V̂_a here, since Δv is
    along V̂_a).  dv (...), phasing (...) broadcast; returns (r, v) (...,3)."""
    r_a, v_a = np.asarray(r_a, float), np.asarray(v_a, float)
    dv = np.asarray(dv, float)[..., None]
    phasing = np.asarray(phasing, float)[..., None]
    vhat = v_a / np.linalg.norm(v_a)
    v_new = v_a + dv * vhat
    vhat_new = v_new / np.linalg.norm(v_new, axis=-1, keepdims=True)
    r_new = r_a - 3.0 * dv * phasing * vhat_new  # McKinley eq. 5 along ⁺V̂_a
    return r_new, v_new


def trade_space(r_a, v_a, r_d, v_d, dv_grid, phasing_grid) -> TradeSpace:
    """Miss distance over Δv (n,) × phasing time (m,) [s] (McKinley eqs. 5, 8–12)."""
    dv = np.asarray(dv_grid, float).ravel()
    ph = np.asarray(phasing_grid, float).ravel()
    r_new, v_new = post_maneuver_state(r_a, v_a, dv[None, :], ph[:, None])
    r_rel = np.asarray(r_d, float) - r_new  # McKinley eq. 9
    v_rel = np.asarray(v_d, float) - v_new
    t_tca = -_dot(r_rel, v_rel) / _dot(v_rel, v_rel)  # McKinley eq. 11
    miss = r_rel + v_rel * t_tca[..., None]  # McKinley eqs. 10, 12
    return TradeSpace(dv, ph, miss, np.linalg.norm(miss, axis=-1), t_tca,
                      -3.0 * dv[None, :] * ph[:, None])


@dataclass(frozen=True)
class GroundTrackInputs:
    """McKinley eq. 13 inputs, SI (see the module docstring for the paper's units)."""

    initial_error_m: float
    error_rate_mps: float
    ballistic_coefficient_m2_per_kg: float
    density_kg_m3: float


def ground_track_error(t, dv, v_orbit, g: GroundTrackInputs):
    """McKinley eq. 13 [m]: Δλ(t) = Δλ0 + (Δλ̇0 − 3ω_e·R_E·Δv/V)·t + ¾·V·ω_e·β·ρ·R_E·t²."""
    t, dv = np.asarray(t, float), np.asarray(dv, float)
    lin = g.error_rate_mps - 3.0 * OMEGA_EARTH * R_EARTH * dv / v_orbit
    quad = 0.75 * v_orbit * OMEGA_EARTH * g.ballistic_coefficient_m2_per_kg * g.density_kg_m3 * R_EARTH
    return g.initial_error_m + lin * t + quad * t * t


def max_ground_track_error(dv, v_orbit, g: GroundTrackInputs):
    """(extreme error [m], time of it [s]) vs Δv: McKinley eq. 14 substituted into eq. 13.

    t_max = 2/(3·ω_e·β·ρ·V)·(3·ω_e·Δv/V − Δλ̇0/R_E); when t_max <= 0 (the error only grows from
    now on the drag side) or there is no drag, the extreme within the coming drift is Δλ0 at t = 0."""
    dv = np.asarray(dv, float)
    drag = OMEGA_EARTH * g.ballistic_coefficient_m2_per_kg * g.density_kg_m3 * v_orbit
    if drag <= 0.0:
        return np.full(dv.shape, g.initial_error_m), np.zeros(dv.shape)
    t_max = 2.0 / (3.0 * drag) * (3.0 * OMEGA_EARTH * dv / v_orbit
                                  - g.error_rate_mps / R_EARTH)  # McKinley eq. 14
    t_max = np.maximum(t_max, 0.0)
    return ground_track_error(t_max, dv, v_orbit, g), t_max
