"""Sensitivity studies: the speed x payload envelope, local elasticities, and Sobol indices (with NaN policies).

Every study evaluates its designs through :func:`linkwear.execution.evaluate_batch`, one call per batch, so a
process pool or a Dask cluster speeds it up unchanged. Wear is the per-cycle total of the chosen form
(``"mean"``: mean-force, the paper's table; ``"exact"``); the wear reduction of a design against a baseline is
``1 - W_design / W_baseline`` with both evaluated at the same settings.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import kinematics, quantities, validate
from ..errors import InvalidInputError
from ..evaluate import PER_DESIGN_FIELDS, Evaluation, Settings
from ..execution import Executor, batch_settings, evaluate_batch, progress_bar, spawn_seeds
from ..mechanism import load_mechanism
from ..space import DesignSpace, check_box
from ..wear import WEAR_FORMS
from . import io
from .designs import check_variables

NAN_POLICIES = ("error", "shrink", "indicator")
"""What the Sobol study does with samples whose output is undefined (designs that do not assemble)."""
SHRINK_FACTOR = 0.9
"""The ``shrink`` policy multiplies the box half-width by this until every sample is defined."""
MAX_SHRINKS = 80
"""... at most this many times (0.9**80 ~ 2e-4 of the requested half-width)."""
DEFAULT_SPEEDS_REV_S = tuple(np.linspace(0.5, 4.0, 8))
"""Envelope crank speeds [rev/s] (the paper's 0.5-4 rev/s)."""
DEFAULT_LOADS_N = tuple(np.linspace(5.0, 100.0, 8))
"""Envelope stance loads [N] (the paper's 5-100 N)."""
BLOCK = 2048
"""Designs per checkpointed block of a large study."""


# ------------------------------------------------------------------------------------------------ helpers
def check_wear_form(form: str) -> str:
    """``form`` if it is a wear form (``"mean"`` or ``"exact"``), else InvalidInputError."""
    return validate.option("wear", form, WEAR_FORMS)


def total_wear(summary: dict, form: str) -> np.ndarray:
    """Total wear per design from an :func:`evaluate_batch` summary, shape (n_design,) [m^3 per cycle]."""
    return summary["wear_total_mean" if form == "mean" else "wear_total_exact"]


BLOCKS_FORMAT = "linkwear evaluated blocks"


def evaluate_blocks(mech, lengths, *, assembly=None, settings=None, executor=None, checkpoint=None, label=None):
    """:func:`evaluate_batch` on blocks of :data:`BLOCK` designs, checkpointing after each block.

    Parameters
    ----------
    lengths : ndarray, shape (n_design, n_length) [m]
    checkpoint : path or None, an ``.npz`` (data only); the blocks of a checkpoint with the same content key (the
        same designs, mechanism description, mode, settings and linkwear version) are reused, one with another
        key is replaced, and a file that is not such a checkpoint is refused (ResultsFileError, one line)
    label : str or None, progress-bar label

    Returns
    -------
    Evaluation, as :func:`evaluate_batch` (blocks read back from the checkpoint rebuilt by
    :meth:`Evaluation.from_arrays`); identical whether resumed or not
    """
    mech = load_mechanism(mech)
    lengths = np.atleast_2d(np.asarray(lengths, dtype=float))
    key = _fingerprint(mech, lengths, assembly, settings)
    n_step = sum(1 for s in mech.steps if s.kind == "circle")
    parts = _load_blocks(checkpoint, key, lengths.shape[0], len(mech.pins), n_step) if checkpoint else []
    starts = range(0, lengths.shape[0], BLOCK)
    bar = progress_bar(lengths.shape[0], label) if label else None
    archive = io.ArrayArchive()  # the blocks saved before are serialised already: a save only adds the new one
    try:
        for n, start in enumerate(starts):
            if n < len(parts):
                _update(bar, parts[n]["assembles"].size)
                continue
            block = lengths[start : start + BLOCK]
            parts.append(evaluate_batch(mech, block, assembly=assembly, settings=settings, executor=executor))
            if checkpoint:
                _save_blocks(checkpoint, key, parts, archive)
            _update(bar, block.shape[0])
    finally:
        if bar is not None:
            bar.close()
    run, mode = batch_settings(mech, settings), mech.assembly(assembly).name
    blocks = [
        p if isinstance(p, Evaluation) else Evaluation.from_arrays(mech, mode, run, lengths[s : s + BLOCK], p)
        for s, p in zip(starts, parts, strict=True)
    ]
    return dataclasses.replace(Evaluation.concat(blocks), mechanism=mech)


def _save_blocks(path, key, parts, archive=None):
    """Save every block so far; ``archive`` (an :class:`~linkwear.studies.io.ArrayArchive` kept across the saves
    of one study) holds the blocks serialised by earlier saves."""
    fields = list(parts[0])
    archive = archive if archive is not None else io.ArrayArchive()
    for n in range(len(archive) // len(fields), len(parts)):
        for k in fields:
            archive.add(f"b{n}_{k}", np.asarray(parts[n][k]))
    archive.save(path, {"format": BLOCKS_FORMAT, "key": key, "blocks": len(parts), "fields": fields})


_TOTALS = ("wear_total_mean", "wear_total_exact")


def _scope(name: str) -> str:
    """The scope of a stored field (a quantity of the table; ``design`` for any other name)."""
    try:
        return quantities.quantity(name).scope
    except quantities.UnknownQuantityError:
        return "design"


def _load_blocks(path, key, n_design, n_pin, n_step=0) -> list:
    """The stored blocks of a checkpoint with this ``key`` (none when there is no file or it has another key).

    Each block must hold every summary field, as numbers of shape (size,) or (size, n_pin).
    """
    if not Path(path).exists():
        return []
    meta, arrays = io.load_arrays(path, what="linkwear checkpoint")
    fields, blocks = meta.get("fields"), meta.get("blocks")
    if meta.get("format") != BLOCKS_FORMAT or not isinstance(fields, list) or not isinstance(blocks, int):
        raise io.ResultsFileError(
            f"The file {str(path)!r} is not a linkwear checkpoint of evaluated designs; {io.FRESH}."
        )
    if meta.get("key") != key:
        return []  # another study's blocks: replaced as this one goes (never reused)
    parts = []
    for n in range(blocks):
        try:
            part = {k: arrays[f"b{n}_{k}"] for k in fields}
        except KeyError:
            raise io.ResultsFileError(
                f"The checkpoint {str(path)!r} is truncated (block {n + 1} of {blocks} is incomplete); {io.FRESH}."
            ) from None
        size = min(BLOCK, n_design - n * BLOCK)
        shapes = {"pin": (size, n_pin), "step": (size, n_step)}  # the rest: (size,)
        complete = set(PER_DESIGN_FIELDS + _TOTALS) <= set(part)
        if not complete or any(
            v.shape != shapes.get(_scope(k), (size,)) or v.dtype.kind not in "biuf" for k, v in part.items()
        ):
            raise io.ResultsFileError(f"The checkpoint {str(path)!r} holds malformed blocks; {io.FRESH}.")
        parts.append(part)
    return parts


def _update(bar, n):
    if bar is not None:
        bar.update(n)


def _fingerprint(mech, lengths, assembly, settings) -> dict:
    """The content key of a set of designs to evaluate: designs, mechanism content, mode, settings, version."""
    record = dataclasses.asdict(settings) if settings is not None else None
    return io.content_key(
        mech,
        assembly=mech.assembly(assembly).name,
        settings=record,
        designs=[list(lengths.shape), hashlib.sha256(lengths.tobytes()).hexdigest()],
        block=BLOCK,
        fields=list(PER_DESIGN_FIELDS),
    )


def require_assembles(mech, designs: dict, *, assembly=None, settings=None, executor=None) -> dict:
    """Evaluate named designs (name -> lengths [m]); InvalidInputError naming the first that does not assemble.

    Returns
    -------
    dict name -> dict of per-design summary values (scalars / per-pin arrays)
    """
    names = list(designs)
    out = evaluate_batch(
        mech, np.stack([designs[n] for n in names]), assembly=assembly, settings=settings, executor=executor
    )
    for i, name in enumerate(names):
        if not out["assembles"][i]:
            mode = mech.assembly(assembly).name
            raise InvalidInputError(
                f"The {name} does not assemble as {mech.name!r} in mode {mode!r} (assembly margin "
                f"{out['margin'][i]:.4f}); give a design that assembles in this mode (see 'linkwear evaluate')."
            )
    return {name: {k: v[i] for k, v in out.items()} for i, name in enumerate(names)}


def assembles_batch(mech, lengths, *, assembly=None, settings=None, executor=None) -> np.ndarray:
    """Which designs assemble at every crank angle (kinematics only; the same test as ``evaluate``).

    Parameters
    ----------
    lengths : ndarray, shape (n_design, n_length) [m]

    Returns
    -------
    ndarray, shape (n_design,) bool
    """
    mech = load_mechanism(mech)
    settings = settings or Settings()
    lengths = np.atleast_2d(np.asarray(lengths, dtype=float))
    if lengths.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    executor = executor or Executor()
    size = executor.chunk_size
    chunks = [lengths[i : i + size] for i in range(0, lengths.shape[0], size)]
    mode = mech.assembly(assembly).name
    parts = executor.map_chunks(_assembles_chunk, chunks, mech, mode, settings.angles, settings.omega)
    return np.concatenate(parts)


def _assembles_chunk(lengths, mech, mode, angles, omega) -> np.ndarray:
    positive = np.all(np.isfinite(lengths) & (lengths > 0), axis=1)
    safe = np.where(positive[:, None], lengths, 1.0)
    if importlib.util.find_spec("numba") is not None:
        from .. import fast

        return positive & fast.assembly_margin(mech, safe, mode, angles)[0]
    kin = kinematics.solve(mech, safe, mode, kinematics.crank_angles(angles), omega)
    return positive & kin.assembles & np.all(np.isfinite(kin.pos), axis=(1, 2, 3))


def _pct(fraction: float) -> str:
    return f"{100 * fraction:g} %"


# ------------------------------------------------------------------------------------------------ envelope
@dataclass(frozen=True)
class EnvelopeResult:
    """Wear of a design and its baseline over a crank-speed x stance-load grid.

    Attributes
    ----------
    speeds : ndarray, shape (n_speed,) [rad/s]
    loads : ndarray, shape (n_load,) [N]
    wear_design, wear_baseline : ndarray, shape (n_speed, n_load) [m^3 per cycle]
    wear_form : str
    """

    speeds: np.ndarray
    loads: np.ndarray
    wear_design: np.ndarray
    wear_baseline: np.ndarray
    wear_form: str

    @property
    def reduction(self) -> np.ndarray:
        """1 - W_design / W_baseline, shape (n_speed, n_load) [-]."""
        return 1.0 - self.wear_design / self.wear_baseline

    @property
    def band(self) -> tuple:
        """(min, max) of the wear reduction over the grid [-]."""
        return float(self.reduction.min()), float(self.reduction.max())


def envelope(
    mech, design, baseline, *, speeds, loads, assembly=None, settings=None, wear="mean", executor=None, progress=True
) -> EnvelopeResult:
    """The wear reduction of ``design`` against ``baseline`` at every (crank speed, stance load).

    Parameters
    ----------
    mech : Mechanism or name
    design, baseline : ndarray, shape (n_length,) [m]
    speeds : sequence of float [rad/s], each > 0
    loads : sequence of float [N], each >= 0
    settings : Settings, everything but ``omega`` and ``load``

    Returns
    -------
    EnvelopeResult
    """
    mech = load_mechanism(mech)
    settings = settings or Settings()
    check_wear_form(wear)
    speeds, loads = np.asarray(speeds, dtype=float), np.asarray(loads, dtype=float)
    require_assembles(
        mech, {"design": design, "baseline": baseline}, assembly=assembly, settings=settings, executor=executor
    )
    pair = np.stack([design, baseline])
    grid = np.empty((speeds.size, loads.size, 2))
    bar = progress_bar(grid.shape[0] * grid.shape[1], "envelope") if progress else None
    try:
        for i, omega in enumerate(speeds):
            for j, load in enumerate(loads):
                point = replace(settings, omega=float(omega), load=float(load))
                out = evaluate_batch(mech, pair, assembly=assembly, settings=point, executor=executor)
                grid[i, j] = total_wear(out, wear)
                _update(bar, 1)
    finally:
        if bar is not None:
            bar.close()
    return EnvelopeResult(speeds, loads, grid[..., 0], grid[..., 1], wear)


# ---------------------------------------------------------------------------------------------- elasticity
@dataclass(frozen=True)
class ElasticityResult:
    """Local elasticities d ln W / d ln L of total wear, by central differences.

    Attributes
    ----------
    names : tuple of str, the links
    step : float [-], the relative step s
    wear : float [m^3 per cycle], at the point
    wear_plus, wear_minus : ndarray, shape (n_var,) [m^3 per cycle], at L (1 + s) and L (1 - s)
    assembles_plus, assembles_minus : ndarray, shape (n_var,) bool
    """

    names: tuple
    step: float
    wear: float
    wear_plus: np.ndarray
    wear_minus: np.ndarray
    assembles_plus: np.ndarray
    assembles_minus: np.ndarray

    @property
    def values(self) -> np.ndarray:
        """d ln W / d ln L per link, NaN where a perturbation does not assemble, shape (n_var,) [-]."""
        s = self.step
        with np.errstate(invalid="ignore"):
            value = (np.log(self.wear_plus) - np.log(self.wear_minus)) / (math.log1p(s) - math.log1p(-s))
        return np.where(self.assembles_plus & self.assembles_minus, value, np.nan)

    @property
    def flags(self) -> list:
        """Per link: "" or "assembly fails at +2 %" (and/or -2 %)."""
        out = []
        for plus, minus in zip(self.assembles_plus, self.assembles_minus, strict=True):
            where = [sign + _pct(self.step) for sign, ok in (("+", plus), ("-", minus)) if not ok]
            out.append("assembly fails at " + " and ".join(where) if where else "")
        return out

    def ranking(self) -> list:
        """The unflagged links, most wear-reducing (most negative elasticity) first."""
        values = self.values
        return [self.names[i] for i in np.argsort(values) if np.isfinite(values[i])]


def elasticity(
    mech, point, *, variables=None, step=0.02, assembly=None, settings=None, wear="mean", executor=None, progress=True
) -> ElasticityResult:
    """d ln W_total / d ln L of each link at ``point``, by central differences at L (1 ± step).

    Parameters
    ----------
    point : ndarray, shape (n_length,) [m], the design about which to differentiate (must assemble)
    variables : sequence of str, the links (default: the design links)
    step : float [-], relative step in (0, 0.5)

    Notes
    -----
    e = [ln W(L (1 + s)) - ln W(L (1 - s))] / [ln(1 + s) - ln(1 - s)]. A link whose + or - perturbation does
    not assemble gets NaN and a flag instead of a number.
    """
    mech = load_mechanism(mech)
    names = check_variables(mech, variables)
    check_wear_form(wear)
    validate.real("step", step, low=0.0, high=0.5, open_low=True, open_high=True, unit="-")
    point = np.asarray(point, dtype=float)
    require_assembles(
        mech,
        {"design at which the elasticities are taken": point},
        assembly=assembly,
        settings=settings,
        executor=executor,
    )
    idx = [mech.length_names.index(n) for n in names]
    rows = np.repeat(point[None, :], 2 * len(names) + 1, axis=0)
    for k, i in enumerate(idx):
        rows[k, i] *= 1.0 + step
        rows[len(names) + k, i] *= 1.0 - step
    out = evaluate_batch(
        mech, rows, assembly=assembly, settings=settings, executor=executor, progress="elasticity" if progress else None
    )
    w, ok, n = total_wear(out, wear), out["assembles"], len(names)
    return ElasticityResult(names, float(step), float(w[-1]), w[:n], w[n:-1], ok[:n], ok[n:-1])


# --------------------------------------------------------------------------------------------------- Sobol
@dataclass(frozen=True)
class SobolResult:
    """First-order and total-effect Sobol indices with their confidence half-widths.

    Attributes
    ----------
    names : tuple of str
    S1, S1_conf, ST, ST_conf : ndarray, shape (n_var,) [-]
    n : int, base samples N; the model ran on N (n_var + 2) points
    seed : int, the recorded seed; sample_seed and analyze_seed are derived from it
    sample_seed, analyze_seed : int
    bounds : ndarray, shape (n_var, 2), the box actually analysed
    policy : dict, how undefined outputs were handled (see :func:`sobol_analyze`)
    """

    names: tuple
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    n: int
    seed: int
    sample_seed: int
    analyze_seed: int
    bounds: np.ndarray
    policy: dict

    def indices(self) -> list:
        """``[{"name", "S1", "S1_conf", "ST", "ST_conf"}]``, one per variable."""
        return [
            {"name": name, "S1": float(a), "S1_conf": float(b), "ST": float(c), "ST_conf": float(d)}
            for name, a, b, c, d in zip(self.names, self.S1, self.S1_conf, self.ST, self.ST_conf, strict=True)
        ]


def sobol_analyze(
    function, problem: dict, *, n=2048, seed=0, nan_policy="error", feasible=None, conf_level=0.95, num_resamples=100
) -> SobolResult:
    """Sobol indices of a vectorised function by SALib (Saltelli/Sobol sampling, no second order).

    Parameters
    ----------
    function : callable, X (n_point, n_var) -> Y (n_point,), NaN where the output is undefined
    problem : dict, a SALib problem (``num_vars``, ``names``, ``bounds``)
    n : int, base samples N, a power of 2 >= 4
    seed : int >= 0; the sampler and the bootstrap get seeds derived from it, so results repeat bit for bit
    nan_policy : "error" | "shrink" | "indicator"
        What to do when some outputs are undefined (SALib would silently return zeros):
        ``error`` raises InvalidInputError saying how many samples failed and where; ``shrink`` narrows the
        box about its centre by :data:`SHRINK_FACTOR` until every sample is defined; ``indicator`` analyses
        the indicator 1[output defined] instead (when every output is defined, the output itself).
    feasible : callable or None, X -> bool (n_point,); a cheap test of definedness for ``shrink``

    Returns
    -------
    SobolResult
    """
    from SALib.analyze import sobol as sobol_analyzer
    from SALib.sample import sobol as sobol_sampler

    _check_sobol_options(n, seed, nan_policy)
    sample_seed, analyze_seed = spawn_seeds(seed, 2)
    analyze_seed = analyze_seed or 1  # SALib treats seed 0 as "no seed"
    x = sobol_sampler.sample(problem, n, calc_second_order=False, seed=sample_seed)
    bounds = np.asarray(problem["bounds"], dtype=float)
    y, bounds, policy = _apply_policy(function, x, bounds, problem, nan_policy, feasible)
    used = dict(problem, bounds=bounds.tolist())
    s = sobol_analyzer.analyze(
        used, y, calc_second_order=False, conf_level=conf_level, num_resamples=num_resamples, seed=analyze_seed
    )
    return SobolResult(
        tuple(problem["names"]),
        np.asarray(s["S1"]),
        np.asarray(s["S1_conf"]),
        np.asarray(s["ST"]),
        np.asarray(s["ST_conf"]),
        int(n),
        int(seed),
        sample_seed,
        analyze_seed,
        bounds,
        policy,
    )


def _check_sobol_options(n, seed, nan_policy):
    if validate.integer("n", n, low=4, fix="Sobol base samples must be a power of 2") & (n - 1):
        validate.fail("n", "a power of 2 >= 4", n, "Sobol base samples must be a power of 2")
    validate.option("nan_policy", nan_policy, NAN_POLICIES)
    validate.integer("seed", seed, low=0)


def _apply_policy(function, x, bounds, problem, policy, feasible):
    """(Y to analyse, bounds analysed, policy record), after checking the whole sample.

    With a ``feasible`` test, definedness is checked with it before ``function`` runs, so a study that stops
    (``error``) or analyses the indicator does not pay for the full evaluation of the sample.
    """
    record = {"name": policy, "n_samples": int(x.shape[0]), "scale": 1.0, "shrink_steps": 0, "quantity": "output"}
    if policy == "shrink":
        centre = bounds.mean(axis=1)
        test = feasible or (lambda pts: np.isfinite(np.asarray(function(pts), dtype=float)))
        scale, steps, n_failed = _shrink(x, centre, test)
        x = centre + scale * (x - centre)
        bounds = centre[:, None] + scale * (bounds - centre[:, None])
        record.update(n_failed=n_failed, scale=scale, shrink_steps=steps)
        return _defined(function(x), x, problem, policy), bounds, record
    ok = np.asarray(feasible(x), dtype=bool) if feasible is not None else None
    y = np.asarray(function(x), dtype=float) if ok is None or ok.all() else None
    ok = np.isfinite(y) if ok is None else ok
    record["n_failed"] = int((~ok).sum())
    if ok.all():
        return _defined(y, x, problem, policy), bounds, record
    if policy == "error":
        raise InvalidInputError(_failure_message(x, ~ok, problem, policy))
    if not ok.any():
        raise InvalidInputError(f"The Sobol output is undefined at every one of the {ok.size} samples.")
    record["quantity"] = "indicator"
    return ok.astype(float), bounds, record


def _defined(y, x, problem, policy) -> np.ndarray:
    """``y`` as floats, checked to be defined everywhere (the definedness test and the output must agree)."""
    y = np.asarray(y, dtype=float)
    bad = ~np.isfinite(y)
    if bad.any():
        raise InvalidInputError(_failure_message(x, bad, problem, policy))
    return y


def _shrink(x, centre, feasible):
    """Smallest number of x SHRINK_FACTOR steps after which every scaled sample is defined.

    Only the samples that failed at the previous scale are re-tested while shrinking; the whole sample is
    tested again at the final scale (and shrinking goes on if any fails there).
    """
    scale, steps, pending, n_failed = 1.0, 0, np.arange(x.shape[0]), None
    while True:
        ok = np.asarray(feasible(centre + scale * (x[pending] - centre)), dtype=bool)
        n_failed = int((~ok).sum()) if n_failed is None else n_failed
        if ok.all() and pending.size == x.shape[0]:
            return scale, steps, n_failed
        if ok.all():
            pending = np.arange(x.shape[0])
            continue
        if steps == MAX_SHRINKS:
            raise InvalidInputError(
                f"The 'shrink' NaN policy narrowed the box {MAX_SHRINKS} times (to {scale:.2e} of its half-width) "
                f"and {int((~ok).sum())} samples are still undefined; the centre itself may not be defined."
            )
        pending, scale, steps = pending[~ok], scale * SHRINK_FACTOR, steps + 1


def _failure_message(x, bad, problem, policy) -> str:
    bounds = np.asarray(problem["bounds"], dtype=float)
    centre, half = bounds.mean(axis=1), np.ptp(bounds, axis=1) / 2
    z = (x - centre) / half
    diff = z[bad].mean(axis=0) - z[~bad].mean(axis=0) if (~bad).any() else z[bad].mean(axis=0)
    top = np.argsort(-np.abs(diff))[:2]
    where = " and ".join(
        f"{'high' if diff[j] > 0 else 'low'} {problem['names'][j]} (failing samples' mean at "
        f"{z[bad, j].mean():+.2f} of the half-width from the centre)"
        for j in top
    )
    return (
        f"The '--nan-policy {policy}' option stops the Sobol study: {int(bad.sum())} of {bad.size} samples are "
        f"undefined (for a linkage: the design does not assemble), mostly at {where}; use "
        "--nan-policy shrink or indicator, or a smaller --box."
    )


def sobol_study(
    mech,
    baseline,
    *,
    variables=None,
    box=0.10,
    n=2048,
    seed=0,
    nan_policy="error",
    assembly=None,
    settings=None,
    wear="mean",
    executor=None,
    checkpoint=None,
    progress=True,
) -> SobolResult:
    """Sobol indices of the normalised total wear W / W_baseline over baseline x (1 ± box).

    Parameters
    ----------
    baseline : ndarray, shape (n_length,) [m], must assemble
    variables : sequence of str (default: the design links)
    box : float [-], half-width of the box relative to each baseline length, in (0, 1)
    n, seed, nan_policy : see :func:`sobol_analyze`; for ``shrink`` the definedness test is the assembly check
        (kinematics only), and the result's ``policy`` gains ``box_requested`` and ``box_used``

    Returns
    -------
    SobolResult
    """
    mech = load_mechanism(mech)
    check_wear_form(wear)
    _check_sobol_options(n, seed, nan_policy)
    names = check_variables(mech, variables)
    check_box(box)
    base = require_assembles(mech, {"baseline": baseline}, assembly=assembly, settings=settings, executor=executor)
    w0 = float(base["baseline"]["wear_total_mean" if wear == "mean" else "wear_total_exact"])
    space = DesignSpace.around(mech, names, float(box), np.asarray(baseline, dtype=float))
    label = "sobol" if progress else None

    def function(x):
        out = evaluate_blocks(
            mech,
            space.lengths(x),
            assembly=assembly,
            settings=settings,
            executor=executor,
            checkpoint=checkpoint,
            label=label,
        )
        return total_wear(out, wear) / w0

    def feasible(x):
        return assembles_batch(mech, space.lengths(x), assembly=assembly, settings=settings, executor=executor)

    result = sobol_analyze(function, space.salib_problem(), n=n, seed=seed, nan_policy=nan_policy, feasible=feasible)
    result.policy.update(box_requested=float(box), box_used=float(box) * result.policy["scale"])
    return result
