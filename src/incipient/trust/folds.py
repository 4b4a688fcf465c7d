"""Cross-fitted band runs: the estimator on every part of the training record, each time with a model that
did not see that part.

The band (:mod:`.band`) measures how large f_hat reads on fault-free data the model was not fitted on.
Calibrated on the held-out last quarter alone, it has seen one stretch of the record (a week of a four-week
record): one weather, one load, one set of set-backs.  Model error that changes from week to week (what a
model carries into later data) shows only as far as that week happens to show it.  With ``band_folds``
= K > 1, the record's segments are cut into K blocks of the held-out share each (the last one being the
held-out part itself); for every other block a model is fitted on the rest of the record (the block cut
out, the pieces on either side kept apart so that no lag bridges the cut) the way the kept model was fitted
(least squares or the ARX start, refined where the kept model was), and the estimator, with the settings
chosen for the kept model, runs on the block.  The band then pools the spurious f_hat of K out-of-sample
weeks instead of one.  Each fold's quantile is kept as well: their spread says how much the week matters.
"""

import copy
import math

import numpy as np

from ..models.arx import LinearARX
from ..models.free_run import refine_free_run

__all__ = ["fold_count", "fold_splits", "refit_like", "fold_runs"]


def _length(seg):  # a segment's rows (shared with .fitting's split)
    return len(next(iter(seg.values())))


def _take(seg, a, b):
    return {k: np.asarray(v)[a:b] for k, v in seg.items()}


def fold_count(fraction, folds):
    """The folds that fit: at most ``folds``, and no more blocks of ``fraction`` than a record holds."""
    return max(1, min(int(folds), int(math.floor(1.0 / fraction + 1e-9)))) if fraction > 0 else 1


def fold_splits(segments, fraction, min_rows, folds):
    """For each earlier block j = 1 .. folds - 1 (counted back from the held-out last block): (training
    pieces, held-out pieces).  A segment is cut into blocks of k = round(n x ``fraction``) rows from its
    end; the earliest block (j = folds - 1) also takes the rows before it when they are fewer than a block
    (what rounding leaves), so that with ``folds`` x ``fraction`` = 1 every row is held out once.  A block
    shorter than ``min_rows`` is skipped for that segment (the segment then trains whole); ``folds`` is
    first cut to :func:`fold_count`.  Returns (j, training pieces, held-out pieces) for the folds that have
    a block in some segment and training data."""
    folds = fold_count(fraction, folds)
    out = []
    for j in range(1, folds):
        train, held = [], []
        for seg in segments:
            n = _length(seg)
            k = int(round(n * fraction))
            b, a = n - j * k, n - (j + 1) * k  # block j: rows a..b
            if j == folds - 1 and a < k:
                a = 0  # the earliest block takes what is left before it (less than a block)
            a = max(a, 0)
            if k < min_rows or b - a < min_rows:
                train.append(seg)
                continue
            held.append(_take(seg, a, b))
            for lo, hi in ((0, a), (b, n)):  # the pieces either side, apart (no lag across the cut)
                if hi - lo >= min_rows:
                    train.append(_take(seg, lo, hi))
        if held and train:
            out.append((j, train, held))
    return out


def refit_like(template, train, start, refined, refine_evaluations, masks=None):
    """A model fitted on ``train`` as the kept one was: ``template`` (unfitted) fitted by batch least squares
    (Eq. 4), the ARX start set where ``start == 'ARX'``, refined for free run where ``refined``."""
    model = copy.deepcopy(template)
    model.fit(train)
    if start == "ARX":
        arx = LinearARX(model.output, model.antecedents).fit(train)
        model.set_confidences(arx.frm_confidences(model), fill_unvisited=False)
    if refined:
        refine_free_run(model, train, max_evaluations=refine_evaluations, masks=masks,
                        fill_unvisited=start != "ARX")
    return model


def fold_runs(template, segments, estimator, rule, opt, start, refined, run, refit_masks=None, score=None,
              check=None):
    """The band's runs on the earlier blocks: ``run(estimator, rule, record)`` -> (t_s, f_hat, valid, ...)
    for each held-out block of each fold of :func:`fold_splits`, with the estimator around a model refitted
    by :func:`refit_like` (``refit_masks(train)``: the refinement's masks, None: every sample counts).
    ``check(model, train)`` may refuse a fold's model (raising ``ValueError``, e.g. the fault channel's
    check: a fold whose channel came out reversed would measure another estimator's error).  Returns
    (runs, folds, scores, notes): a list of (t_s, f_hat, valid, record) per block and the fold of each (1, 2, ...);
    per fold that ran ``score(model, held)`` (e.g. the held-out free-run error; empty without ``score``);
    what was left out and why.  Each run also carries its held-out record: (t_s, f_hat, valid, record)."""
    runs, folds, scores, notes = [], [], [], []
    n = fold_count(opt.validation_fraction, opt.band_folds)
    if n < opt.band_folds:
        notes.append(f"band: {n} fold(s), not {opt.band_folds}: blocks of {opt.validation_fraction:g} of a record "
                     f"fit only {n} times")
    splits = fold_splits(segments, opt.validation_fraction, opt.min_validation_rows, n)
    missing = sorted(set(range(1, n)) - {j for j, _, _ in splits})
    if missing:
        notes.append(f"band: fold(s) {missing} left out (their blocks are shorter than {opt.min_validation_rows} rows)")
    for j, train, held in splits:
        try:
            model = refit_like(template, train, start, refined, opt.refine_evaluations,
                               refit_masks(train) if refit_masks is not None else None)
            if check is not None:
                check(model, train)
        except ValueError as err:
            notes.append(f"band fold {j} left out: {' '.join(str(err).split())}")
            continue
        if score is not None:
            scores.append(float(score(model, held)))
        est = estimator.with_model(model)
        for h in held:
            runs.append((*run(est, rule, h)[:3], h))
            folds.append(j)
    return runs, folds, scores, notes
