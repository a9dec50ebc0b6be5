"""NASA CARA's default parameters of Pc3D_Hall in one place (CARA note §3.6,
default_params_Pc3D_Hall, confirmed there by the testDefaultParams unit test), and the constants
that live inside its code (§2.3, §3.1, §3.3, §3.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rmm.risk._ndtr import erfcinv  # scalar, without importing scipy (0.2-0.3 s)


@dataclass(frozen=True)
class Params:
    """Settings of one nc3d run; the defaults are CARA's (CARA note §3.6).

    gamma: Coppola's tolerance for the linear time bounds (§3.2), in (0, 1);
    n_eph: points of the initial time grid (§3.2); pop_maxiter: peak-overlap iterations (§2.3);
    fclip: eigenvalue floor factor, floor (fclip·HBR)² (§2.3, §2.4); pc_tiny: Nc at or below it is 0;
    n_refine_max: refinement passes (§3.3); md2_cut: MS2eff above which the rate is 0 without
    quadrature (§3.1, ≈ the smallest M² with exp(−M²/2) = 0 in double)."""

    gamma: float = 1e-16
    n_eph: int = 101
    pop_maxiter: int = 100
    fclip: float = 1e-4
    pc_tiny: float = 1e-300
    rate_tiny: float = 1e-300           # §3.1: any Ṅc <= this is 0
    md2_cut: float = 1491.0
    n_refine_max: int = 250             # §3.3
    peak_tol: float = 0.2               # §3.3 g: drop to a neighbour, as a share of the peak
    share_tol: float = 0.02             # §3.3 g: trapezoid share of one point
    gamma_dur: float = 1e-6             # §3.3: max(1e-6, gamma) in CARA
    max_neph_doubling: int = 8 * 101    # §3.3 rule 1: grids are doubled while Neph <= this
    leb_rel: float = 1e-3               # §3.1: LebNumb counts sphere points above this share of the max
    # §2.3 POP iteration
    pop_md2_tol: tuple[float, float] = (1e-12, 1e-6)
    pop_max_rel_energy_change: float = 0.10
    pop_energy_samples: int = 201

    def __post_init__(self):
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma}")
        if self.n_eph < 3:
            raise ValueError(f"n_eph must be at least 3, got {self.n_eph}")

    @property
    def pop_avg_iter(self) -> int:      # §2.3: derived iteration thresholds
        return min(35, round(0.35 * self.pop_maxiter))

    @property
    def pop_acc_iter(self) -> int:
        return min(25, round(0.25 * self.pop_maxiter))

    @property
    def pop_osc_iter(self) -> int:
        return min(15, round(0.15 * self.pop_maxiter))

    @property
    def rate_cut_ratio(self) -> float:
        """ρ = exp(−x²/2)/√(2π), x = √2 erfcinv(γ_dur) (§3.3): the share of the peak rate below
        which a point no longer belongs to the conjunction (2.5409e-6)."""
        x = math.sqrt(2.0) * float(erfcinv(max(self.gamma_dur, self.gamma)))
        return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


DEFAULTS = Params()
