"""Model fitting as evidence for the label and the geometry (issue 25: objects in any orientation).

The label network reads a crop, a height map and a size; in a pile a lying bottle, half hidden, can look like a
cup or a box to it. The catalogue's models say what the points *are*: each kind's registration residual
(`registration.fit_kinds`) measures how well that kind, in any orientation, explains the candidate's points.

- **Label.** When the network is unsure (its top probability below `CONFIDENT`), the kinds of its `TOP_KINDS`
  most probable labels are registered to the points and each label's probability is weighed by its fit:
  ``p_k * exp(-(residual_k - best residual) / RESIDUAL_SCALE)``, renormalised to the mass those labels had (the
  other labels keep theirs). A candidate that none of them explains (best residual above `UNEXPLAINED`) is
  labelled ``other``, its scores unchanged: a low confidence (the network's own probability of ``other``),
  which the grounder reports instead of guessing (`lpmtool.reference`).
- **Shapes.** A confident cup, cube, gear or ball is checked against its model (`override_shape`): where
  another of the four fits clearly better, it takes the label. A candidate seen only in part (behind a nearer
  object, or cut by the image's border) is not: its points are one face of the object, which another shape (a
  thin gear on its edge) can explain better than the object's own model.
- **Geometry.** A label that names a catalogue kind fixes the geometry class (a bottle is a cylinder however it
  lies; the geometry element's fits assume an upright object, so a lying bottle's flat side looks like a box).
  When the label is confident, or its registration explains the points (residual within
  `registration.EXPLAINED_RESIDUAL`), the geometry is that kind's; otherwise the geometry element's own answer
  stands (``other``, the paper's space where kinds are ``other``, an unsure and unexplained label).

Both answers are per candidate, independent of the batch (the network's rows and each registration are), so a
candidate gets the same label and geometry in every configuration.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from lpmtool.perception.registration import EXPLAINED_RESIDUAL, Registration, fit_kinds
from lpmtool.perception.shape_models import ShapeModel, library
from lpmtool.symbols.vocabulary import OTHER_LABEL

#: The network's top probability at or above which its label stands without model evidence.
CONFIDENT = 0.9
#: How many of the network's most probable labels are registered when it is unsure.
TOP_KINDS = 3
#: Labels below this probability are not registered (their fit could not change the answer).
MIN_PROBABILITY = 0.02
RESIDUAL_SCALE = 0.0005  # m: a fit this much worse than the best divides a label's odds by e
UNEXPLAINED = 0.003  # m: a best residual above this means none of the labels' models explains the points
#: m: a confident cup, cube, gear or ball whose own model fits worse than this has the other shapes fitted ...
OVERRIDE_RESIDUAL = 0.001
#: m: ... and takes the label of one that fits at least this much better (`override_shape`)
OVERRIDE_GAIN = 0.0005


def kind_of_label(label: str, models: dict[str, ShapeModel] | None = None) -> str | None:
    """The catalogue kind a label names (a YCB label, or a kind such as ``cup``), or None (``other``)."""
    models = models or library()
    for kind, m in models.items():
        if label in (m.label, kind):
            return kind
    return None


def weigh_labels(scores: dict[str, float], fits: dict[str, Registration]) -> tuple[str, dict[str, float]]:
    """(label, scores) once the registrations `fits` (label -> its kind's registration) have spoken: each fitted
    label's probability weighed by its fit, renormalised to the fitted labels' mass; ``other`` when no fit
    explains the points (`UNEXPLAINED`), with the scores unchanged."""
    if not fits:
        return max(scores, key=scores.get), dict(scores)
    best = min(f.residual for f in fits.values())
    if best > UNEXPLAINED:
        return OTHER_LABEL, dict(scores)
    mass = sum(scores[k] for k in fits)
    weights = {k: scores[k] * float(np.exp(-(f.residual - best) / RESIDUAL_SCALE)) for k, f in fits.items()}
    total = sum(weights.values())
    out = dict(scores)
    for k, w in weights.items():
        out[k] = round(mass * w / total, 4) if total > 0 else scores[k]
    return max(out, key=out.get), out


def recognise(labels: list[dict], local_points: Sequence[np.ndarray],
              models: dict[str, ShapeModel] | None = None,
              partly_seen: Callable[[int], bool] | None = None, *, check_shapes: bool = True) -> list[dict]:
    """The label element's answers (``label``, ``label_scores`` per candidate) with model evidence where the
    network is unsure; each answer also carries ``label_fit``, the residual (m) of its label's kind, or None
    when no registration ran for it, and ``label_fits`` (kind -> `Registration`, what ran; `pd:6dof` reuses
    them): both kept out of the world model by the pipeline. `partly_seen(i)` (whether the camera saw only part
    of candidate i; asked only of the candidates `override_shape` would check) keeps a confident label.

    `check_shapes=False` leaves `override_shape` for later: the confident shape labels it would check keep the
    network's answer and carry ``shape_pending`` (True), for the caller to pass to `override_shape` when the
    label's value matters (`lpmtool.perception.pipeline`: a query for a shape, the geometry and the pose read it,
    the world model keeps it). The check only trades one shape for another, so an answer to "is it a chips
    can?" is the same before it as after."""
    models = models or library()
    unsure, asks = [], []
    for i, ans in enumerate(labels):
        scores = ans["label_scores"]
        if max(scores.values()) >= CONFIDENT:
            continue
        ranked = sorted((k for k in scores if scores[k] >= MIN_PROBABILITY and kind_of_label(k, models)),
                        key=lambda k: -scores[k])[:TOP_KINDS]
        if ranked:
            unsure.append(i)
            asks.append(ranked)
    out = [{**ans, "label_fit": None, "label_fits": {}} for ans in labels]
    confident = [i for i in range(len(labels)) if i not in set(unsure)]
    if check_shapes:
        out = override_shape(out, local_points, confident, models, partly_seen)
    else:
        for i in shape_checked(out, confident, models):
            out[i]["shape_pending"] = True
    if not unsure:
        return out
    # one batch for every unsure candidate and its labels' kinds; each fit depends on its own points only
    fits = fit_kinds([local_points[i] for i in unsure], [[kind_of_label(k, models) for k in ranked] for ranked in asks],
                     models)
    for i, ranked, per_kind in zip(unsure, asks, fits, strict=True):
        mine = {k: per_kind[kind_of_label(k, models)] for k in ranked}
        label, scores = weigh_labels(labels[i]["label_scores"], mine)
        out[i] = {"label": label, "label_scores": scores,
                  "label_fit": mine[label].residual if label in mine else None,
                  "label_fits": {kind_of_label(k, models): f for k, f in mine.items()}}
    return out


def geometry_from_label(geometry: dict, label: dict, models: dict[str, ShapeModel] | None = None) -> dict:
    """The geometry element's answer `geometry` (``geometry``, ``geometry_scores``), with the geometry class of
    the label's kind when the label is confident or its registration explains the points."""
    models = models or library()
    kind = kind_of_label(label["label"], models)
    if kind is None:
        return geometry
    fit = label.get("label_fit")
    confident = label["label_scores"].get(label["label"], 0.0) >= CONFIDENT
    if confident or (fit is not None and fit <= EXPLAINED_RESIDUAL):
        return {**geometry, "geometry": models[kind].geometry}
    return geometry


def shape_kinds(models: dict[str, ShapeModel] | None = None) -> list[str]:
    """The catalogue kinds without a YCB label (cup, cube, gear, ball): the labels `override_shape` trades."""
    return [k for k, m in (models or library()).items() if m.label is None]


def shape_checked(answers: list[dict], confident: Sequence[int], models: dict[str, ShapeModel] | None = None
                  ) -> list[int]:
    """The candidates of `confident` whose label `override_shape` checks: those labelled with a shape kind."""
    shapes = set(shape_kinds(models))
    return [i for i in confident if answers[i]["label"] in shapes]


def override_shape(answers: list[dict], local_points: Sequence[np.ndarray], confident: Sequence[int],
                   models: dict[str, ShapeModel], partly_seen: Callable[[int], bool] | None = None) -> list[dict]:
    """The answers of `confident` candidates labelled with a shape kind (cup, cube, gear, ball: the catalogue kinds
    without a YCB label), checked against their models: each one's own kind is registered (`fit_kinds`; `pd:6dof`
    reuses the fit), and where it fits worse than `OVERRIDE_RESIDUAL` the other shapes are fitted too; one that
    fits at least `OVERRIDE_GAIN` better takes the label, the two labels' probabilities swapped (the network was
    sure of the shape, the model says which). The network confuses these four in piles with near certainty (a
    lying cup seen as a cube at 0.999, a gear on its edge as a cup): on the 30 benchmark piles, 35 of 309
    such labels were wrong; this rule measured 17 more right, 4 of them lost (2026-12-25). A candidate for which
    `partly_seen(i)` holds keeps its label."""
    shapes = shape_kinds(models)
    todo = [i for i in shape_checked(answers, confident, models) if not (partly_seen and partly_seen(i))]
    if not todo:
        return answers
    out = list(answers)
    own = fit_kinds([local_points[i] for i in todo], [[answers[i]["label"]] for i in todo], models)
    poor = [(i, fits) for i, fits in zip(todo, own, strict=True)
            if fits[answers[i]["label"]].residual > OVERRIDE_RESIDUAL]
    others = fit_kinds([local_points[i] for i, _ in poor],
                       [[k for k in shapes if k != answers[i]["label"]] for i, _ in poor], models) if poor else []
    alternatives = dict(zip([i for i, _ in poor], others, strict=True))
    for i, fits in zip(todo, own, strict=True):
        label = answers[i]["label"]
        fits = {**fits, **alternatives.get(i, {})}
        best = min(fits, key=lambda k: fits[k].residual)
        scores = dict(answers[i]["label_scores"])
        if best != label and fits[best].residual < fits[label].residual - OVERRIDE_GAIN:
            scores[label], scores[best] = scores.get(best, 0.0), scores[label]
            label = best
        out[i] = {**answers[i], "label": label, "label_scores": scores, "label_fit": fits[label].residual,
                  "label_fits": fits}
    return out
