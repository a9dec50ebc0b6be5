"""Settings for the tests that assess many CDMs to check something other than the decision (JSON
shape, chunking, batch plumbing, reports): the decision's Monte Carlo capped at 20,000 sample
pairs. At full size it runs ~400 hits' worth of samples where the 2-D and 3-D values disagree —
on the slow fixture encounters (geo_slow, formation_pair: the MC's grid path) 15-30 s each —
which would multiply the suite's time for nothing those tests look at.
tests/test_assess_decision.py checks the decision itself at full size."""

from rmm.config import Settings

QUICK_MC_SAMPLES = 20_000
QUICK_MC_TOML = f"[montecarlo]\nmax_samples = {QUICK_MC_SAMPLES}\n"


def quick_mc(settings: Settings | None = None) -> Settings:
    s = settings or Settings()
    return s.model_copy(update={"montecarlo": s.montecarlo.model_copy(
        update={"max_samples": QUICK_MC_SAMPLES})})
