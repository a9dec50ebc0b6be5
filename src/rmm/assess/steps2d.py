"""Turn parsed CDMs into risk results an operator can trust: `assess_cdm`, `assess_file`, and
`assess_many` / `assess_files` for many at once (one array call per step across the CDMs; the
single-CDM functions are these with one CDM, so there is one code path).

Frame: both states at TCA in one inertial frame (EME2000/GCRF as given; ITRF turned into a
pseudo-inertial frame aligned with ITRF at TCA, v_in = v + ω⊕×r). In CARA's order (research note
§5.2): each object's RTN covariance is rotated into that frame with the RTN basis of the CDM's own
inertial state of the object (as CARA and Orekit do), then the states alone are moved linearly to
the refined TCA for the 2-D Pc (covariances unchanged); the 3-D checks get the CDM's own states.
Units: SI (m, m/s, m², s). Assumptions of the 2-D Pc (Aida §2.1): straight-line relative motion,
static, uncorrelated Gaussian position errors. Whether they hold, and which Pc is recommended, is
NASA CARA's PcMultiStep decision (rmm.risk.multistep documents it, rmm.assess.steps3d computes it):
data-quality gates, the 2-D Pc, CARA's usage-violation indicators, the curvilinear 3-D Nc where
they fire, the Monte Carlo where 2-D and 3-D disagree. `pc.recommended` is the only number the
risk level reads; `pc.recommended_reason` says why it is that one.

The HBR: rmm.assess.hbr (its precedence rules).
"""

from __future__ import annotations

import math
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np

from rmm.assess import steps3d
from rmm.assess.hbr import resolve_hbr
from rmm.assess.inputs import checked_covariance, describe, inertial_states
from rmm.assess.result import (
    Assessment,
    Encounter2D,
)
from rmm.cdm import read_cdm
from rmm.config import RiskSettings, Settings
from rmm.errors import CovarianceError, RmmError
from rmm.fmt import iso
from rmm.geometry.encounter import (
    MIN_RELATIVE_SPEED,
    mahalanobis_2d,
    precise_plane,
    principal_axes,
    refine_tca,
)
from rmm.geometry.frames import cov_rtn_to_inertial, rtn_basis
from rmm.risk import pc2d
from rmm.risk.hbr_shapes import pc_chan, pc_foster
from rmm.risk.maxpc import alfano_max, frisbee_max, repair_cov2

# ----------------------------------------------------------------------------- entry points


def assess_file(path: Path | str, settings: Settings, hbr_override: float | None = None,
                lenient: bool = False) -> Assessment:
    """Read and assess one CDM file. Never raises for a bad file: `error` holds the reason."""
    return assess_files([path], settings, hbr_override=hbr_override, lenient=lenient)[0]


def assess_files(paths: list[Path | str], settings: Settings, hbr_override: float | None = None,
                 lenient: bool = False) -> list[Assessment]:
    """Read and assess CDM files together (`assess_many`); element i is `assess_file(paths[i])`."""
    out: list[Assessment | None] = []
    read, where = [], []
    for path in paths:
        name = str(path)
        try:
            result = read_cdm(path, lenient=lenient, max_bytes=settings.cdm.max_file_bytes)
        except RmmError as exc:
            out.append(Assessment(file=name, error=exc.one_line()))
            continue
        except Exception as exc:  # a bug in the reader must not stop the other files
            out.append(Assessment(file=name, error=_internal(exc)))
            continue
        where.append(len(out))
        out.append(None)
        read.append((name, result))
    done = assess_many([r.cdm for _, r in read], settings, hbr_override=hbr_override,
                       sources=[name for name, _ in read])
    for k, a, (_, result) in zip(where, done, read, strict=True):
        a.warnings[:0] = list(result.warnings)
        out[k] = a
    return out


def assess_cdm(cdm: Any, *, settings: Settings, hbr_override: float | None = None,
               source: str | None = None) -> Assessment:
    """Assess a parsed CDM. A CDM that cannot be assessed gives an Assessment with `error` set."""
    return assess_many([cdm], settings, hbr_override=hbr_override, sources=[source])[0]


def assess_many(cdms: list[Any], settings: Settings, *, hbr_override: float | None = None,
                sources: list[str | None] | None = None) -> list[Assessment]:
    """Assess parsed CDMs together, one array call per step across all of them (rmm batch gives
    chunks of `batch.chunk_size`).

    Element i is what assessing cdms[i] alone gives (`assess_cdm` is this with one CDM), exactly,
    but for the nc3d numbers: rmm.risk.nc3d.nc3d_many of a chunk agrees with nc3d of one event to
    1e-9 relative. A CDM that cannot be assessed gets `error` set (the same one-line reason as
    alone) and never affects the others: per-CDM refusals happen per CDM (`_gather`), the array
    steps refuse the events whose single-event computation would raise, and anything unforeseen
    makes the chunk assess its CDMs one by one.
    """
    sources = list(sources) if sources is not None else [None] * len(cdms)
    out = [Assessment(file=s) for s in sources]
    try:
        _assess_chunk(cdms, out, settings, hbr_override)
    except Exception as exc:
        if len(cdms) == 1:  # never let one CDM take down a batch
            out[0].error = exc.one_line() if isinstance(exc, RmmError) else _internal(exc)
        else:  # a bug, or an input no step foresaw: alone, it fails only its own CDM
            out = [assess_many([c], settings, hbr_override=hbr_override, sources=[s])[0]
                   for c, s in zip(cdms, sources, strict=True)]
    return out


def _internal(exc: Exception) -> str:
    text = str(exc).replace("\n", " ")
    return f"internal error (a bug, please report it): {type(exc).__name__}: {text}"


# ----------------------------------------------------------------------------- per-CDM inputs


def _get(obj: Any, name: str, default: Any = None) -> Any:
    return getattr(obj, name, default) if obj is not None else default



class _Events:
    """The CDMs of a chunk that passed the per-CDM checks, stacked: row i is assessment a[i].

    r1, v1, r2, v2 (n, 3) inertial [m, m/s], the CDM's own states at the CDM's TCA (never moved);
    r1t, v1t, r2t, v2t the same moved linearly to the refined TCA (`_refine_tca`; the 2-D step
    uses these); cov1, cov2 (n, 6, 6) RTN (zeros when absent, has1 / has2 False); cin1, cin2 the
    same in the inertial frame, rotated with the CDM's own states (`_inertial_covariances`);
    hbr (n,) [m]. `alive` is cleared for an event that a step refuses (its `error` is then set)."""

    def __init__(self, rows: list[tuple]):
        a, tca, r1, v1, r2, v2, c1, c2, hbr = zip(*rows, strict=True)
        self.a, self.tca = list(a), list(tca)
        self.r1, self.v1, self.r2, self.v2 = (np.array(x, dtype=float) for x in (r1, v1, r2, v2))
        self.r1t, self.v1t, self.r2t, self.v2t = (x.copy() for x in (self.r1, self.v1, self.r2,
                                                                     self.v2))
        self.has1 = np.array([c is not None for c in c1])
        self.has2 = np.array([c is not None for c in c2])
        zero = np.zeros((6, 6))
        self.cov1 = np.array([zero if c is None else c for c in c1], dtype=float)
        self.cov2 = np.array([zero if c is None else c for c in c2], dtype=float)
        self.cin1 = np.zeros_like(self.cov1)
        self.cin2 = np.zeros_like(self.cov2)
        self.pos_ld = np.zeros((len(a), 3, 3), dtype=np.longdouble)  # C1 + C2 position, inertial
        self.dt = np.zeros(len(a))  # the TCA refinement [s]
        self.hbr = np.array(hbr, dtype=float)
        n = len(self.a)
        self.miss_xy = np.zeros((n, 2))
        self.cov_xy = np.zeros((n, 2, 2))
        self.miss_p = np.zeros((n, 2))  # the miss in the principal axes of cov_xy (the Pc's input)
        self.var_p = np.zeros((n, 2))  # the eigenvalues of cov_xy (clipped: repaired)
        self.foster_circle = np.full(n, np.nan)  # foster of the HBR disk (for a square shape)
        self.alive = np.ones(n, dtype=bool)

    def refuse(self, i: int, exc: Exception) -> None:
        self.a[i].error = exc.one_line() if isinstance(exc, RmmError) else _internal(exc)
        self.alive[i] = False

    def refuse_where(self, ix: np.ndarray, bad: np.ndarray, scalar_call) -> np.ndarray:
        """Events ix[bad] get the error that `scalar_call(i)` (the single-event computation)
        raises; the ones for which it does not raise stay. Returns the events still alive."""
        for i in ix[bad]:
            try:
                scalar_call(int(i))
            except Exception as exc:
                self.refuse(int(i), exc)
        return ix[self.alive[ix]]


def _gather(cdms: list[Any], out: list[Assessment], settings: Settings,
            hbr_override: float | None) -> _Events | None:
    """Per CDM: identity, states, covariances, HBR; the refusals (one CDM each) happen here."""
    rows = []
    for cdm, a in zip(cdms, out, strict=True):
        try:
            describe(cdm, a)
            r1, v1, r2, v2 = inertial_states(cdm, a)
            covs = [checked_covariance(obj, summary, a)
                    for obj, summary in ((cdm.object1, a.objects[0]), (cdm.object2, a.objects[1]))]
            if covs[0] is None and covs[1] is None:
                raise CovarianceError("neither object has a covariance: no Pc can be computed")
            a.hbr_m, a.hbr_source = resolve_hbr(cdm, settings.risk, hbr_override)
        except RmmError as exc:
            a.error = exc.one_line()
            continue
        except Exception as exc:  # never let one CDM take down a batch
            a.error = _internal(exc)
            continue
        rows.append((a, _get(cdm.relative, "tca"), r1, v1, r2, v2, covs[0], covs[1], a.hbr_m))
    return _Events(rows) if rows else None


# ----------------------------------------------------------------------------- array steps


def _assess_chunk(cdms: list[Any], out: list[Assessment], settings: Settings,
                  hbr_override: float | None) -> None:
    ev = _gather(cdms, out, settings, hbr_override)
    if ev is None:
        return
    speed = np.linalg.norm(ev.v2 - ev.v1, axis=-1)
    for a, s in zip(ev.a, speed.tolist(), strict=True):
        a.relative_speed_mps = s
    slow = speed < settings.assess.min_relative_speed_mps
    # CARA's order (research note §5.2 steps 1, 5): each RTN covariance rotated with the CDM's
    # own state of its object, then the states (not the covariances) moved to the refined TCA
    _inertial_covariances(ev, np.arange(len(ev.a)), settings)
    _no_encounter_plane(ev, np.flatnonzero(slow & ev.alive), settings)
    ix = np.flatnonzero(~slow & ev.alive)
    for step in (_refine_tca, _relative_rtn, _encounter_plane, _pc_2d):
        ix = step(ev, ix, settings)
    _checks_3d(ev, np.flatnonzero(ev.alive), settings, slow)
    for i in ix[ev.alive[ix]].tolist():
        _compare_reported(ev.a[i], settings.assess.max_pc_difference)
        _risk(ev.a[i], settings.risk)


def _no_encounter_plane(ev: _Events, ix: np.ndarray, settings: Settings) -> None:
    """Relative speed below assess.min_relative_speed_mps: no 2-D Pc, only the 3-D checks."""
    cfg = settings.assess
    miss = np.linalg.norm(ev.r2[ix] - ev.r1[ix], axis=-1).tolist()
    for i, m in zip(ix.tolist(), miss, strict=True):
        a = ev.a[i]
        a.miss_distance_m = m
        a.pc.unavailable_reason = (
            f"relative speed {a.relative_speed_mps:.3g} m/s is below "
            f"assess.min_relative_speed_mps = {cfg.min_relative_speed_mps:g}: the encounter plane "
            f"is undefined, no 2-D Pc")
        a.warnings.append(a.pc.unavailable_reason)


def _refine_tca(ev: _Events, ix: np.ndarray, settings: Settings) -> np.ndarray:
    """Shift both states linearly to the closest approach (the CDM TCA is rounded) into r1t, v1t,
    r2t, v2t; the CDM's own states and the inertial covariances stay as they are."""
    cfg = settings.assess
    speed = np.linalg.norm(ev.v2[ix] - ev.v1[ix], axis=-1)
    ix = ev.refuse_where(ix, ~(speed > MIN_RELATIVE_SPEED), lambda i: refine_tca(
        ev.r1[i], ev.v1[i], ev.r2[i], ev.v2[i]))
    dt, ev.r1t[ix], ev.v1t[ix], ev.r2t[ix], ev.v2t[ix] = refine_tca(ev.r1[ix], ev.v1[ix],
                                                                      ev.r2[ix], ev.v2[ix])
    ev.dt[ix] = dt
    for i, shift in zip(ix.tolist(), dt.tolist(), strict=True):
        a = ev.a[i]
        a.tca_shift_s = shift
        if ev.tca[i] is not None:
            a.tca_refined = iso(ev.tca[i] + timedelta(seconds=shift))
        if abs(shift) > cfg.max_tca_shift_s:
            a.warnings.append(f"TCA refinement moved the closest approach by {shift:+.3f} s "
                              f"(more than assess.max_tca_shift_s = {cfg.max_tca_shift_s:g} s)")
    return ix


def _rtn_refusals(ev: _Events, ix: np.ndarray, r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Refuse the events whose RTN frame does not exist (zero position or r × v)."""
    with np.errstate(invalid="ignore", over="ignore"):
        ok = ((np.linalg.norm(r[ix], axis=-1) > 0)
              & (np.linalg.norm(np.cross(r[ix], v[ix]), axis=-1) > 0))
    return ev.refuse_where(ix, ~ok, lambda i: rtn_basis(r[i], v[i]))


def _relative_rtn(ev: _Events, ix: np.ndarray, settings: Settings) -> np.ndarray:
    """Object 2 relative to object 1 at the refined TCA, in object 1's RTN frame there, and the
    miss distance."""
    ix = _rtn_refusals(ev, ix, ev.r1t, ev.v1t)
    basis1 = rtn_basis(ev.r1t[ix], ev.v1t[ix])
    dr, dv = ev.r2t[ix] - ev.r1t[ix], ev.v2t[ix] - ev.v1t[ix]
    rtn_r = (basis1 @ dr[..., None])[..., 0].tolist()
    rtn_v = (basis1 @ dv[..., None])[..., 0].tolist()
    miss = np.linalg.norm(dr, axis=-1).tolist()
    for k, i in enumerate(ix.tolist()):
        a = ev.a[i]
        a.miss_rtn_m, a.relative_velocity_rtn_mps, a.miss_distance_m = rtn_r[k], rtn_v[k], miss[k]
    return ix


def _inertial_covariances(ev: _Events, ix: np.ndarray, settings: Settings) -> np.ndarray:
    """Each object's RTN covariance in the inertial frame (rmm.geometry.frames.cov_rtn_to_inertial), rotated
    with the CDM's own state of that object: a CDM's RTN frame is the one of its state at its TCA
    (CARA rotates with that state, then refines the TCA; rotating with the refined state instead
    moves Pc by up to 1.5 % on thin CARA covariances)."""
    ld = np.longdouble
    for r, v, has, cov, cin in ((ev.r1, ev.v1, ev.has1, ev.cov1, ev.cin1),
                                (ev.r2, ev.v2, ev.has2, ev.cov2, ev.cin2)):
        ix = np.concatenate([_rtn_refusals(ev, ix[has[ix]], r, v), ix[~has[ix]]])
        ix.sort()
        j = ix[has[ix]]
        # in long double for the 2-D path (rmm.geometry.encounter.precise_plane says why)
        full = cov_rtn_to_inertial(cov[j].astype(ld), r[j].astype(ld), v[j].astype(ld))
        cin[j] = full.astype(float)
        ev.pos_ld[j] += full[:, :3, :3]
    return ix


def _encounter_plane(ev: _Events, ix: np.ndarray, settings: Settings) -> np.ndarray:
    """Encounter-plane miss and combined covariance (Aida §2.4) at the refined TCA, repaired
    when not PD (eigenvalues clipped at (1e-4 HBR)², rmm.risk.maxpc.repair_cov2), and their
    principal-axes form in extended precision, which the Pc is computed from
    (rmm.geometry.encounter.precise_plane)."""
    enc = precise_plane(ev.r1[ix], ev.v1[ix], ev.r2[ix], ev.v2[ix], ev.dt[ix], ev.pos_ld[ix])
    cov_raw = enc.cov_xy
    cov_xy, _ = repair_cov2(cov_raw, ev.hbr[ix])
    floor = (1e-4 * ev.hbr[ix]) ** 2
    repaired = np.isfinite(enc.var_principal).all(-1) & (enc.var_principal[:, 1] < floor)
    ev.miss_xy[ix] = enc.miss_xy
    ev.cov_xy[ix] = cov_xy
    ev.miss_p[ix] = enc.miss_principal
    ev.var_p[ix] = np.maximum(enc.var_principal, floor[:, None])
    rep = np.flatnonzero(repaired)
    for i, e in zip(ix[rep].tolist(), enc.var_principal[rep, ::-1].tolist(), strict=True):
        a = ev.a[i]
        a.covariance_repaired = True
        a.covariance_notes.append(
            f"combined encounter-plane covariance not positive definite (eigenvalues "
            f"{e[0]:.4g}, {e[1]:.4g} m²): repaired by eigenvalue clipping")
    for i, e in zip(ix.tolist(), encounter2d_many(ev.miss_xy[ix], ev.cov_xy[ix]), strict=True):
        ev.a[i].encounter = e
        ev.a[i].hbr_shape = settings.risk.hbr_shape
    return ix


def _pc_2d(ev: _Events, ix: np.ndarray, settings: Settings) -> np.ndarray:
    """Foster (Aida eq. 1), Chan (Chan eqs. 1-3), and the maximum Pc: Alfano's (Aida eqs. 2-3)
    when both objects have a covariance, Frisbee's when one has none; for the hard body of
    risk.hbr_shape (rmm.risk.hbr_shapes: Chan for the disk of equal area)."""
    shape = settings.risk.hbr_shape
    # the principal-axes form: Pc is invariant under the rotation of the plane, and the thin
    # covariances keep their small eigenvalue (rmm.geometry.encounter.precise_plane)
    miss, hbr = ev.miss_p[ix], ev.hbr[ix]
    cov = np.zeros((ix.size, 2, 2))
    cov[:, 0, 0], cov[:, 1, 1] = ev.var_p[ix, 0], ev.var_p[ix, 1]
    p_foster, p_chan = pc_foster(miss, cov, hbr, shape), pc_chan(miss, cov, hbr, shape)
    ev.foster_circle[ix] = p_foster if shape == "circle" else pc2d.foster(miss, cov, hbr)
    one = ~(ev.has1[ix] & ev.has2[ix])  # one object without covariance: Frisbee
    p_max = np.full(ix.size, np.nan)
    k2 = np.full(ix.size, np.nan)
    dil = np.zeros(ix.size, dtype=bool)
    p_max[one] = frisbee_max(miss[one], cov[one], hbr[one], shape)
    m = alfano_max(miss[~one], cov[~one], hbr[~one], shape)
    p_max[~one], k2[~one], dil[~one] = m.pc, m.k2, m.dilution_side

    def alone(k: int) -> None:  # the single-event calls, which raise for an invalid case
        pc_foster(miss[k], cov[k], hbr[k], shape)
        pc_chan(miss[k], cov[k], hbr[k], shape)
        (frisbee_max if one[k] else alfano_max)(miss[k], cov[k], hbr[k], shape)

    invalid = np.isnan(p_foster) | np.isnan(p_max)
    for k in np.flatnonzero(invalid).tolist():
        try:
            alone(k)
        except Exception as exc:
            ev.refuse(int(ix[k]), exc)
    values = zip(ix.tolist(), one.tolist(), p_foster.tolist(), p_chan.tolist(), p_max.tolist(),
                 k2.tolist(), dil.tolist(), strict=True)
    for i, frisbee, pf, pch, pm, k2i, dli in values:
        if ev.alive[i]:
            _fill_pc(ev.a[i], frisbee, pf, pch, pm, k2i, dli)
    return ix[ev.alive[ix]]


def _fill_pc(a: Assessment, frisbee: bool, pf: float, pch: float, pm: float, k2: float,
             dilution: bool) -> None:
    pc = a.pc
    pc.foster, pc.chan = _f(pf), _f(pch)
    if frisbee:
        pc.frisbee_max = _clip_pc(pm)
        pc.max, pc.max_method = pc.frisbee_max, "frisbee"
        missing, known = ((a.objects[0].label, a.objects[1].label) if not a.objects[0].has_covariance
                          else (a.objects[1].label, a.objects[0].label))
        a.covariance_notes.append(
            f"{missing} has no covariance: foster and chan use {known}'s covariance only; "
            f"the recommended Pc is Frisbee's maximum Pc")
        pc.recommended, pc.recommended_method = pc.frisbee_max, "frisbee_max"
    else:
        pc.alfano_max = _clip_pc(pm)
        pc.alfano_k2 = _f(k2)
        pc.dilution_side = bool(dilution)
        pc.max, pc.max_method = pc.alfano_max, "alfano"
        pc.recommended, pc.recommended_method = pc.foster, "foster"


def _checks_3d(ev: _Events, ix: np.ndarray, settings: Settings, slow: np.ndarray) -> None:
    """nc3d, usage-violation indicators, Monte Carlo and the recommendation (rmm.assess.steps3d).

    Given the CDM's own states (not moved to the refined TCA: CARA passes the states that are
    NOT TCA-corrected to its 2D-Nc/3D-Nc, research note §5.2 step 5) and the inertial
    covariances; the nc3d and Monte Carlo times are therefore seconds from the CDM's TCA."""
    ix = ix[ev.alive[ix]]
    shape = settings.risk.hbr_shape
    # nc3d integrates a sphere of radius HBR: for a square hard body the 3-D step compares it
    # with the disk's Foster, and the square's comes back afterwards
    square = [] if shape == "circle" else [i for i in ix.tolist()
                                           if ev.a[i].pc.foster is not None]
    own = {i: ev.a[i].pc.foster for i in square}
    for i in square:
        pc = ev.a[i].pc
        pc.foster = float(ev.foster_circle[i])
        if pc.recommended_method == "foster":
            pc.recommended = pc.foster
    steps3d.apply_3d_many([ev.a[i] for i in ix.tolist()], ev.r1[ix], ev.v1[ix], ev.cin1[ix],
                  ev.r2[ix], ev.v2[ix], ev.cin2[ix], settings)
    for i in square:
        a = ev.a[i]
        a.pc.foster = own[i]
        method = a.pc.recommended_method
        if method in ("foster", "foster_unvalidated"):
            a.pc.recommended = own[i]
        elif method in ("nc3d", "montecarlo"):
            a.warnings.append(f"the recommended {method} Pc is for a sphere of radius HBR; the "
                              f"2-D Pc of the {shape} hard body is pc.foster = {own[i]:.3e}")
    for i in ix[slow[ix]].tolist():
        a = ev.a[i]
        if a.pc.unavailable_reason and a.pc.recommended is not None:
            _risk(a, settings.risk)


def _f(x: Any) -> float | None:
    v = float(np.asarray(x, dtype=float))
    return v if math.isfinite(v) else None


def _clip_pc(x: Any) -> float | None:
    """A maximum-Pc formula can exceed 1 near zero miss (Aida eq. 2 is ∝ 1/l²): clip to [0, 1]."""
    v = float(np.asarray(x, dtype=float))
    if math.isnan(v):
        return None
    return min(max(v, 0.0), 1.0)


def encounter2d(miss_xy: np.ndarray, cov_xy: np.ndarray) -> Encounter2D:
    major, minor, angle = principal_axes(cov_xy)
    return Encounter2D(
        miss_xy_m=miss_xy.tolist(), cov_xy_m2=cov_xy.tolist(),
        sigma_major_m=float(major), sigma_minor_m=float(minor),
        angle_deg=math.degrees(float(angle)), mahalanobis=float(mahalanobis_2d(miss_xy, cov_xy)))


def encounter2d_many(miss_xy: np.ndarray, cov_xy: np.ndarray) -> list[Encounter2D]:
    """`encounter2d` of (n, 2) misses and (n, 2, 2) covariances, in array calls."""
    major, minor, angle = principal_axes(cov_xy)
    maha = mahalanobis_2d(miss_xy, cov_xy)
    cols = (miss_xy.tolist(), cov_xy.tolist(), major.tolist(), minor.tolist(),
            np.degrees(angle).tolist(), maha.tolist())
    return [Encounter2D(miss_xy_m=m, cov_xy_m2=c, sigma_major_m=s1, sigma_minor_m=s2,
                        angle_deg=ang, mahalanobis=q)
            for m, c, s1, s2, ang, q in zip(*cols, strict=True)]


def _compare_reported(a: Assessment, max_diff: float) -> None:
    rep, ours = a.pc_reported, a.pc.foster
    if rep is None or ours is None or not math.isfinite(rep):
        return
    if rep > 0:
        a.pc_relative_difference = (ours - rep) / rep
        if abs(a.pc_relative_difference) > max_diff:
            a.warnings.append(
                f"our foster Pc {ours:.3e} differs from the CDM's reported {rep:.3e} by "
                f"{100 * a.pc_relative_difference:+.1f} % (the sender's HBR or method may differ; "
                f"HBR here {a.hbr_m:g} m from {a.hbr_source})")


def _risk(a: Assessment, risk: RiskSettings) -> None:
    a.alert_pc = risk.alert_pc
    pc = a.pc.recommended
    if pc is None:
        return
    a.risk = risk.level_for(pc)
    a.alert = pc >= risk.alert_pc
