r"""Which Pc `rmm assess` recommends: NASA CARA's PcMultiStep decision (CARA note §4, §5.2, §6.2;
/work/shared/research/curvilinear-nc.md), on numbers only. rmm.assess.steps3d computes the numbers and
calls these functions in this order:

1. Data-quality gates (§4). Before any Pc: a position variance >= (0.99·10·6378135 m)²
   (`huge_position_variance`), a negative diagonal variance (refused by rmm.assess), an all-zero
   position diagonal (rmm.assess: that object has no covariance, Frisbee's maximum Pc). After the
   2-D Pc: a zero velocity covariance of either object (`zero_velocity_covariance`: all-zero
   velocity diagonal or all-zero position-velocity block) keeps the 2-D Pc, with no indicators and
   no 3-D (CARA's PcMultiStep stops there).
2. The 2-D Pc: Foster on the TCA-corrected states (rmm.assess; CARA uses PcCircle, the same
   integral).
3. CARA's usage-violation indicators of the 2-D Pc on the states that are not TCA-corrected
   (rmm.risk.usage, UsageViolationPc2D, §5.1). `short_term_valid` = none fired and all
   converged; then the 2-D Pc is recommended.
4. The 3-D Nc only where they fire or did not converge (rmm.risk.nc3d, Pc3D_Hall): with the whole
   encounter segment as initial window when Extended or Offset fired or the indicators did not
   converge (CARA method 3.5), else Coppola's start (method 3.0) (`nc3d_window`); then its own
   indicators (`nc3d_indicators`, §5.2 step 4).
5. The recommendation (`recommend`; the rule of the brief: a number may lower a risk level only
   when a second, independent method supports it; in doubt, the higher Pc and a warning):
   a. no converged 3-D Nc: the 2-D Pc stays, "foster_unvalidated", with a warning;
   b. a converged 3-D Nc without 3-D violations, at the same or a higher risk level and alert
      state than the 2-D Pc, within `disagreement_factor` of it: the 3-D Nc;
   c. otherwise — it would lower the level or clear the alert, the two differ by more than the
      factor (unless both are below `disagreement_min_pc`), or the 3-D indicators fired — the
      equinoctial Monte Carlo decides (`montecarlo_question` says why it runs; CARA's
      PcMultiStepWithSDMC runs SDMC when the 3-D Nc had violations). The Monte Carlo *confirms*
      a value x when x lies in its 95 % Clopper-Pearson interval, x has the risk level and alert
      state of the Monte Carlo estimate, and the run covered every sampled encounter
      (`confirms`); it *excludes* a value outside that interval. The recommended value is the
      one it confirms while it excludes the other; where it confirms both (they agree at its
      risk level), the larger of the two; else — both inside its interval but not both at its
      level (too few hits: it cannot tell them apart), a window that missed sampled encounters,
      neither confirmed — or where no Monte Carlo could run, the largest of the values (2-D,
      3-D and the Monte Carlo estimate) is recommended, with a warning saying why;
   d. after a, b or c: a Monte Carlo (run for c, when the 3-D Nc is missing, or forced with
      --mc) whose whole 95 % interval lies above the recommended value, at a higher risk level
      or alert state, raises the recommendation to its estimate (`raise_to_montecarlo`).
   Without a 2-D Pc (no encounter plane) the 3-D Nc, else the Monte Carlo, is the only value.

Every function here is pure: numbers in, numbers and sentences out (tests/test_multistep.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# §4: CARA's PcMultiStep refuses a position variance at or above (0.99·10·R_E)² (R_E = 6378135 m)
MAX_POSITION_VARIANCE = (0.99 * 10.0 * 6378135.0) ** 2
# §5.2 step 4: the 3-D Inaccurate indicator compares AvgLebNumb with 1 % of the 5810 sphere points
LEBEDEV_REFERENCE = 58.1


@dataclass(frozen=True)
class Cutoffs:
    """PcMultiStep's cut-offs (CARA note §5.2; rmm.config.ValiditySettings carries the same)."""

    usage_extended: float = 0.02
    usage_offset: float = 0.01
    usage_inaccurate: float = 0.02
    nc3d_extended: float = 0.5          # CARA's code (its header text says 0.05)
    nc3d_offset: float = 0.75
    nc3d_inaccurate: float = 0.01
    nc3d_inaccurate_min_nc: float = 1e-15
    disagreement_factor: float = 100.0
    disagreement_min_pc: float = 1e-10

    @classmethod
    def from_settings(cls, s) -> Cutoffs:
        return cls(**{k: getattr(s, k) for k in cls.__dataclass_fields__ if hasattr(s, k)})


@dataclass(frozen=True)
class Scale:
    """Risk levels, highest first, as (name, min_pc) pairs, and the alert threshold."""

    levels: tuple[tuple[str, float], ...]
    alert_pc: float

    @classmethod
    def from_risk(cls, risk) -> Scale:
        return cls(tuple((lv.name, lv.min_pc) for lv in risk.levels), risk.alert_pc)

    def rank(self, pc: float) -> int:
        """0 for the lowest level, one more per level above it."""
        n = len(self.levels)
        for k, (_, lo) in enumerate(self.levels):
            if lo <= pc:
                return n - 1 - k
        return 0

    def alert(self, pc: float) -> bool:
        return pc >= self.alert_pc

    def severity(self, pc: float) -> tuple[int, bool]:
        return self.rank(pc), self.alert(pc)

    def name(self, pc: float) -> str:
        return self.levels[len(self.levels) - 1 - self.rank(pc)][0]


# ----------------------------------------------------------------------------- step 1: gates


def huge_position_variance(cov) -> bool:
    """§4: a position variance at or above (0.99·10·6378135 m)²: the covariance says the object is
    anywhere within ten Earth radii; CARA computes no Pc from it."""
    d = np.diagonal(np.asarray(cov, dtype=float))[:3]
    return bool(np.any(d >= MAX_POSITION_VARIANCE))


def zero_velocity_covariance(cov) -> str | None:
    """§4, after the 2-D Pc: why this 6×6 covariance has no velocity uncertainty (all-zero
    velocity diagonal, or all-zero position-velocity block), else None."""
    c = np.asarray(cov, dtype=float)
    if not np.any(np.diagonal(c)[3:]):
        return "velocity variances all zero"
    if not np.any(c[3:, :3]) and not np.any(c[:3, 3:]):
        return "position-velocity covariance block all zero"
    return None


# ----------------------------------------------------------------------------- step 4: the 3-D Nc


def nc3d_window(fired: list[str] | tuple[str, ...], converged: bool) -> str | None:
    """§5.2 step 4: "segment" (the whole encounter segment, CARA method 3.5) when Extended or
    Offset fired or the indicators did not converge; None (Coppola's start, method 3.0) else."""
    if not converged or "extended" in fired or "offset" in fired:
        return "segment"
    return None


def nc3d_indicators(t_a_conj: float, t_b_conj: float, t_a: float, t_b: float,
                    avg_leb_numb: float, nc: float | None, cut: Cutoffs = Cutoffs()
                    ) -> tuple[dict[str, float | None], list[str]]:
    """§5.2 step 4, the 3-D Nc's own indicators and those that fired:
    extended = (TbConj − TaConj)/(T_B − T_A) > 0.5; offset = max(TaConj/T_A, TbConj/T_B) > 0.75;
    inaccurate = max(0, (58.1 − AvgLebNumb)/58.1) > 0.01, waived when Nc < 1e-15.
    A value that cannot be computed is None and does not fire, as a NaN does not in CARA's
    comparisons: a converged Nc has a conjunction interval unless Nc = 0, where the 2-D Pc's
    disagreement with it sends the event to the Monte Carlo anyway (`montecarlo_question`)."""
    def finite(*xs):
        return all(x is not None and math.isfinite(x) for x in xs)

    ext = off = inacc = None
    if finite(t_a_conj, t_b_conj, t_a, t_b) and t_b > t_a:
        ext = (t_b_conj - t_a_conj) / (t_b - t_a)
        if t_a != 0 and t_b != 0:
            off = max(t_a_conj / t_a, t_b_conj / t_b)
    if finite(avg_leb_numb):
        inacc = max(0.0, (LEBEDEV_REFERENCE - avg_leb_numb) / LEBEDEV_REFERENCE)
    values = {"extended": ext, "offset": off, "inaccurate": inacc}
    fired = []
    if ext is not None and ext > cut.nc3d_extended:
        fired.append("extended")
    if off is not None and off > cut.nc3d_offset:
        fired.append("offset")
    waived = nc is not None and math.isfinite(nc) and nc < cut.nc3d_inaccurate_min_nc
    if not waived and inacc is not None and inacc > cut.nc3d_inaccurate:
        fired.append("inaccurate")
    return values, fired


# ----------------------------------------------------------------------------- step 5: recommend


@dataclass(frozen=True)
class McEvidence:
    """What the decision reads from a Monte Carlo run (rmm.risk.montecarlo.MonteCarloResult)."""

    estimate: float
    lo: float                    # 95 % Clopper-Pearson interval
    hi: float
    hits: int
    trials: int
    covers: bool = True          # every sampled encounter was inside the window
    capped: bool = False         # its sample count was cut at the cap


@dataclass(frozen=True)
class Evidence:
    """The numbers of one event. pc2d: the 2-D Pc (None: no encounter plane); short_term_valid:
    the usage-violation verdict (None: not computed); pc3d: the 3-D Nc's Pc when converged, else
    None; nc3d_fired: its indicators that fired; mc: the Monte Carlo, when it ran."""

    pc2d: float | None
    short_term_valid: bool | None
    pc3d: float | None = None
    nc3d_fired: tuple[str, ...] = ()
    mc: McEvidence | None = None
    gate: str | None = None      # step 1's reason for keeping the 2-D Pc (zero velocity cov.)


@dataclass
class Recommendation:
    value: float | None
    method: str | None           # foster, foster_unvalidated, nc3d, montecarlo
    reason: str
    warnings: list[str] = field(default_factory=list)


def _e(x: float) -> str:
    return f"{x:.3e}"


def differ(a: float, b: float, cut: Cutoffs = Cutoffs()) -> bool:
    """The two values differ by more than the factor (0 against anything above the floor does),
    unless both are below `disagreement_min_pc`."""
    hi, lo = max(a, b), min(a, b)
    if hi < cut.disagreement_min_pc:
        return False
    return lo <= 0 or hi / lo > cut.disagreement_factor


def montecarlo_question(e: Evidence, scale: Scale, cut: Cutoffs = Cutoffs()) -> str | None:
    """Why the Monte Carlo must decide this event (rule 5c / the missing 3-D Nc of 5a), or None.
    Read before the Monte Carlo runs (e.mc is ignored)."""
    if e.gate is not None or (e.short_term_valid is not False and e.pc2d is not None):
        return None
    if e.pc3d is None:
        return "no converged 3-D Nc"
    if e.pc2d is None:
        return None
    if e.nc3d_fired:
        return f"the 3-D Nc's own indicators fired ({', '.join(e.nc3d_fired)})"
    if scale.rank(e.pc3d) < scale.rank(e.pc2d) or (scale.alert(e.pc2d) and not scale.alert(e.pc3d)):
        what = "clear the alert" if scale.alert(e.pc2d) and not scale.alert(e.pc3d) else \
            "lower the risk level"
        return f"the 3-D Nc {_e(e.pc3d)} would {what} of the 2-D Pc {_e(e.pc2d)}"
    if differ(e.pc2d, e.pc3d, cut):
        return (f"the 3-D Nc {_e(e.pc3d)} and the 2-D Pc {_e(e.pc2d)} differ by more than "
                f"{cut.disagreement_factor:g}x")
    return None


def confirms(mc: McEvidence | None, x: float | None, scale: Scale) -> bool:
    """The Monte Carlo confirms x: x in its 95 % interval, at the risk level and alert state of its
    estimate, and the run covered every sampled encounter (a window that misses some makes the
    estimate a lower bound, which confirms nothing)."""
    if mc is None or x is None or not mc.covers or mc.trials <= 0:
        return False
    return mc.lo <= x <= mc.hi and scale.severity(x) == scale.severity(mc.estimate)


def _mc_text(mc: McEvidence) -> str:
    cap = ", capped" if mc.capped else ""
    return (f"Monte Carlo {_e(mc.estimate)} (95 % {_e(mc.lo)} .. {_e(mc.hi)}, "
            f"{mc.hits}/{mc.trials} hits{cap})")


def recommend(e: Evidence, scale: Scale, cut: Cutoffs = Cutoffs()) -> Recommendation:
    """The recommended Pc, its method and the reason (module doc, step 5)."""
    rec = _recommend(e, scale, cut)
    return raise_to_montecarlo(rec, e.mc, scale)


def _recommend(e: Evidence, scale: Scale, cut: Cutoffs) -> Recommendation:
    if e.pc2d is None:                                   # no encounter plane
        return _without_2d(e)
    if e.gate is not None:                               # 5, step 1 after the 2-D Pc
        return Recommendation(e.pc2d, "foster", f"2-D Pc kept: {e.gate} (CARA's PcMultiStep "
                              f"runs no indicators and no 3-D Nc then)")
    if e.short_term_valid is None:
        return Recommendation(e.pc2d, "foster", "2-D Pc: the 3-D checks are switched off "
                              "(validity.nc3d = false)")
    if e.short_term_valid:
        return Recommendation(e.pc2d, "foster", "2-D Pc: no usage-violation indicator fired")
    if e.pc3d is None:                                   # 5a
        return Recommendation(e.pc2d, "foster_unvalidated",
                              "2-D Pc, not validated: the indicators say the 2-D assumptions "
                              "fail and no converged 3-D Nc replaces it",
                              ["the 2-D Pc is shown unvalidated: usage violations and no "
                               "converged 3-D Nc"])
    question = montecarlo_question(e, scale, cut)
    if question is None:                                 # 5b
        return Recommendation(e.pc3d, "nc3d", "3-D Nc: the indicators fired and the 3-D Nc "
                              "keeps the 2-D Pc's risk level or raises it")
    return _decided_by_montecarlo(e, question, scale)   # 5c


def _without_2d(e: Evidence) -> Recommendation:
    if e.pc3d is not None:
        return Recommendation(e.pc3d, "nc3d", "3-D Nc: no 2-D Pc (no encounter plane)",
                              ["no 2-D Pc to compare with: the 3-D Nc stands alone"])
    if e.mc is not None and e.mc.trials > 0:
        return Recommendation(e.mc.estimate, "montecarlo", "Monte Carlo: no 2-D Pc and no "
                              "converged 3-D Nc", ["the Monte Carlo is the only value"])
    return Recommendation(None, None, "no Pc: no 2-D Pc and no converged 3-D Nc")


def _largest(e: Evidence) -> tuple[float, str]:
    cands = [(e.pc2d, "foster"), (e.pc3d, "nc3d")]
    if e.mc is not None and e.mc.trials > 0:
        cands.append((e.mc.estimate, "montecarlo"))
    return max(((v, m) for v, m in cands if v is not None), key=lambda vm: vm[0])


def _decided_by_montecarlo(e: Evidence, question: str, scale: Scale) -> Recommendation:
    mc = e.mc
    if mc is None:
        value, method = _largest(e)
        return Recommendation(value, method, f"the larger value: {question} and no Monte Carlo "
                              f"could decide", [f"{question}; no Monte Carlo ran: the larger "
                              f"value ({method}) is recommended"])
    ok3, ok2 = confirms(mc, e.pc3d, scale), confirms(mc, e.pc2d, scale)
    in3, in2 = (x is not None and mc.lo <= x <= mc.hi for x in (e.pc3d, e.pc2d))
    text = _mc_text(mc)
    if ok3 and not in2:
        return Recommendation(e.pc3d, "nc3d", f"3-D Nc, confirmed by the {text}, which excludes "
                              f"the 2-D Pc ({question})")
    if ok2 and not in3:
        return Recommendation(e.pc2d, "foster", f"2-D Pc, confirmed by the {text}, which "
                              f"excludes the 3-D Nc ({question})")
    if ok2 and ok3:                                      # they agree, at the MC's level
        value, method = max((e.pc2d, "foster"), (e.pc3d, "nc3d"), key=lambda vm: vm[0])
        return Recommendation(value, method, f"the larger of the 2-D Pc and the 3-D Nc, both "
                              f"confirmed by the {text} ({question})")
    value, method = _largest(e)
    if not mc.covers:
        why = "missed sampled encounters outside its window"
    elif in2 and in3:
        why = "cannot tell them apart" + (" (sample count capped)" if mc.capped else "")
    else:
        why = "confirms neither"
    return Recommendation(value, method, f"the larger value: {question}; the {text} {why}",
                          [f"{question}; the {text} {why}: the larger value ({method}) is "
                           f"recommended"])


def raise_to_montecarlo(rec: Recommendation, mc: McEvidence | None, scale: Scale
                        ) -> Recommendation:
    """Rule 5d: a Monte Carlo whose whole 95 % interval lies above the recommended value, at a
    higher risk level or alert state, raises the recommendation to its estimate."""
    if mc is None or rec.value is None or mc.trials <= 0 or rec.method == "montecarlo":
        return rec
    if mc.lo > rec.value and scale.severity(mc.estimate) > scale.severity(rec.value):
        was = f"{rec.method} {_e(rec.value)}"
        return Recommendation(mc.estimate, "montecarlo",
                              f"Monte Carlo: its 95 % interval lies above the {was} "
                              f"({_mc_text(mc)})", rec.warnings + [
                                  f"the {_mc_text(mc)} lies above the {was}: raised to the "
                                  f"Monte Carlo estimate"])
    return rec
