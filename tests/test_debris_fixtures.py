"""The debris fixtures (fixtures/cdm/leo_debris_*: secondaries whose covariance is a Gaussian in
equinoctial elements, in-track sigma 10, 100, 400 km, radial 50 m to 1 km, 14.7 km/s) against
the two methods that read that Gaussian as it is, and against the one that does not:

* the curvilinear 3-D Nc (rmm.risk.nc3d) lies inside the equinoctial Monte Carlo's 99 %
  Clopper-Pearson interval (rmm.risk.montecarlo; samples propagated with exact two-body motion,
  no linearisation: the two share the equinoctial representation, not the POP linearisation or
  the rate integral);
* where CARA's usage-violation indicators say the 2-D Pc is valid, it is within CARA's
  Inaccurate cut-off (1 − exp(−|ln ratio|) ≤ 0.02) of the 3-D Nc — on these fixtures and on
  every other fixture and CARA sample the indicators pass;
* sampling the same covariance as a Cartesian Gaussian (`sampling="cartesian"`) puts the far
  in-track samples on the orbit's tangent, s²/2r above the orbit (1.6 km at s = 150 km against
  a radial sigma of 50 m), and misses the hits: its 99 % interval excludes the 3-D Nc and the
  equinoctial estimate — why rmm samples in equinoctial elements.

Sample counts are sized for 20-40 expected hits (about 1 s of two-body Monte Carlo each on 2
cores); the seeds are fixed, so the outcome is reproducible."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import assess_file
from rmm.config import Settings
from rmm.risk.montecarlo import clopper_pearson, montecarlo_pc, sdmc_window
from rmm.risk.nc3d import nc3d
from support.cdm_paths import SAMPLES

FIXTURES = Path(__file__).parents[1] / "fixtures" / "cdm"
DEBRIS = ["leo_debris_10km", "leo_debris_100km", "leo_debris_400km", "leo_debris_100km_low"]
# the validity check only: no 3-D step and no Monte Carlo inside assess
NO_MC = Settings().model_copy(update={"montecarlo": Settings().montecarlo.model_copy(
    update={"resolve": False})})


def _inputs(path: Path):
    """(r1, v1, cov1, r2, v2, cov2, hbr) exactly as rmm assess hands its 3-D step, and the
    Assessment."""
    import rmm.assess.steps3d as a3

    seen = {}

    def record(assessments, r1, v1, c1, r2, v2, c2, settings):
        seen["x"] = (r1[0], v1[0], c1[0], r2[0], v2[0], c2[0], assessments[0].hbr_m)
        a3_apply(assessments, r1, v1, c1, r2, v2, c2, settings)

    a3_apply = a3.apply_3d_many
    a3.apply_3d_many = record
    try:
        a = assess_file(path, NO_MC, lenient=True)
    finally:
        a3.apply_3d_many = a3_apply
    assert a.error is None, a.error
    return seen["x"], a


@pytest.fixture(scope="module")
def debris():
    return {stem: _inputs(FIXTURES / f"{stem}.kvn") for stem in DEBRIS}


def test_the_fixtures_are_what_the_issue_describes(debris):
    for stem, (x, a) in debris.items():
        r1, v1, c1, r2, v2, c2, hbr = x
        assert 14e3 < np.linalg.norm(v2 - v1) < 15.5e3 and 10 <= hbr <= 20, stem
        assert a.objects[1].object_type == "DEBRIS"
        assert 1.5e3 <= a.miss_distance_m <= 30e3, stem
    pcs = {stem: a.pc.foster for stem, (_, a) in debris.items()}
    assert sum(pc > 1e-5 for pc in pcs.values()) >= 2, pcs


# (stem, sample pairs, seed): 27-67 expected hits each
MC_CASES = [("leo_debris_10km", 1_200_000, 11), ("leo_debris_100km", 4_000_000, 12),
            ("leo_debris_400km", 1_600_000, 31)]


@pytest.mark.parametrize("stem, n, seed", MC_CASES)
def test_nc3d_inside_the_equinoctial_monte_carlo_99(debris, stem, n, seed):
    x, _ = debris[stem]
    res = nc3d(*x)
    assert res.converged, res.reason
    window = sdmc_window(res.t_a_conj, res.t_b_conj, res.t_a, res.t_b)
    mc = montecarlo_pc(*x, window=window, limits=(res.t_a, res.t_b), n_samples=n, seed=seed,
                       workers=2)
    lo, hi = clopper_pearson(mc.hits, mc.trials, 0.99)
    print(f"{stem}: nc3d {res.pc:.4e}, MC {mc.hits}/{mc.trials} = {mc.estimate:.4e} "
          f"99% [{lo:.4e}, {hi:.4e}]")
    assert mc.window_covers and mc.hits >= 10
    assert lo <= res.pc <= hi


def _inaccurate(a: float, b: float) -> float:
    """CARA's Inaccurate form, 1 − exp(−|ln(a/b)|)."""
    return 1.0 - math.exp(-abs(math.log(a / b)))


VALID_FILES = (sorted(FIXTURES.glob("*.kvn")) + sorted(SAMPLES.glob("*.cdm")))


def test_2d_within_the_inaccurate_cutoff_of_3d_where_the_indicators_say_valid():
    """Every fixture and CARA sample whose indicators all pass: the 2-D Pc (Foster) and the
    curvilinear 3-D Nc agree to CARA's Inaccurate cut-off (0.02), where both are above 1e-30
    (below, a ratio of negligible numbers means nothing)."""
    cut = Settings().validity.usage_inaccurate
    checked = []
    for path in VALID_FILES:
        x, a = _inputs(path)
        if not a.short_term_valid or not (a.pc.foster or 0) > 1e-30:
            continue
        res = nc3d(*x)
        assert res.converged, (path.name, res.reason)
        worst = _inaccurate(a.pc.foster, res.pc)
        checked.append((path.stem, a.pc.foster, res.pc, worst))
        assert worst <= cut, (path.name, a.pc.foster, res.pc, worst)
    names = {c[0] for c in checked}
    assert set(DEBRIS) <= names, names          # the debris fixtures are among them
    assert len(checked) >= 15


def test_cartesian_sampling_misses_the_hits_on_curved_debris(debris):
    x, _ = debris["leo_debris_400km"]
    res = nc3d(*x)
    window = sdmc_window(res.t_a_conj, res.t_b_conj, res.t_a, res.t_b)
    kw = dict(window=window, limits=(res.t_a, res.t_b), n_samples=800_000, seed=21, workers=2)
    eq = montecarlo_pc(*x, **kw)
    cart = montecarlo_pc(*x, sampling="cartesian", **kw)
    lo_e, hi_e = clopper_pearson(eq.hits, eq.trials, 0.99)
    lo_c, hi_c = clopper_pearson(cart.hits, cart.trials, 0.99)
    print(f"nc3d {res.pc:.3e}; equinoctial {eq.hits}/{eq.trials} [{lo_e:.3e}, {hi_e:.3e}]; "
          f"cartesian {cart.hits}/{cart.trials} [{lo_c:.3e}, {hi_c:.3e}]")
    assert lo_e <= res.pc <= hi_e
    assert hi_c < res.pc and hi_c < eq.estimate      # the Cartesian one excludes both
    assert cart.hits <= eq.hits / 5
