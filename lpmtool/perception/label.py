"""Label elements ``ld:*``: a 4-layer MLP (256-128-64-32) on a 32×32 RGB crop of each candidate, its height map
and its size.

The crop is the candidate's pixel bounding box, padded to a square around its centre, with every pixel that is
not the candidate's set to black (so neighbours and the table do not leak into the label), resized to 32×32.
A crop has no scale (a 5 cm cube and a 20 cm crackers box fill the same 32×32), so the network also gets the
candidate's metric size from its points in the table frame (`shape_features`: the two horizontal extents along
the principal axes and the height, robust percentiles, in decimetres): what a person uses to tell a red cube
from a red box. Neither shows shape: seen from above, a red cube, a red ball and a red cup are all a red blob
(the validation set's confusions were among these kinds). The candidate's depth does, so the network also gets
its `height_map`: the height above the table of each of its pixels, in the crop's square, 16×16, over its
maximum (a ball's is a dome, a cube's a plateau, a cup's a rim around a lower floor).
The network (scikit-learn ``MLPClassifier``) gives a distribution over the 8 YCB labels, the 4 object kinds
(cup, gear, cube, ball) and ``other``. In the paper's 124-symbol space the kinds are not labels: `__call__`
with ``space="paper"`` reports them as ``other`` (their scores summed into it). All candidates of an observation go through one ``predict_proba`` call.

Training data comes from rendered scenes (`lpmtool.evaluation.label_training`, which calls into this module, never
the reverse); this module only knows crops and their labels, and perception only loads a fitted model
(`load_label_model`) or is handed one. The fitted network is saved as plain numpy arrays (its weights,
`Network`) with its metadata as JSON (`lpmtool.model_files`: no pickle, nothing in the file can run code):
predicting needs numpy only, so a cold `lpmtool ground` does not
import scikit-learn (about 1 s here) to unpickle an estimator.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from lpmtool import paths
from lpmtool.errors import BadInput
from lpmtool.symbols.vocabulary import ALL_LABELS, OTHER_LABEL, labels

CLASSES: tuple[str, ...] = (*ALL_LABELS, OTHER_LABEL)
CROP_SIZE = 32
MODEL_FILE = "label_mlp.npz"


def _square_box(pixels: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Rows and columns of flat `pixels` in the square canvas centred on their bounding box, and its side."""
    rows, cols = np.divmod(pixels, width)
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    side = int(max(r1 - r0, c1 - c0))
    return rows - r0 + (side - (r1 - r0)) // 2, cols - c0 + (side - (c1 - c0)) // 2, side


def crop(rgb: np.ndarray, pixels: np.ndarray, size: int = CROP_SIZE) -> np.ndarray:
    """The masked, square, `size`×`size` RGB crop (uint8) of the candidate made of flat `pixels`."""
    h, w = rgb.shape[:2]
    rr, cc, side = _square_box(pixels, w)
    canvas = np.zeros((side, side, 3), dtype=np.uint8)
    rows, cols = np.divmod(pixels, w)
    canvas[rr, cc] = rgb[rows, cols, :3]
    return cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA)


def crops(rgb: np.ndarray, pixel_sets: Sequence[np.ndarray]) -> np.ndarray:
    """(N, 32, 32, 3) uint8 crops of the candidates."""
    if not pixel_sets:
        return np.zeros((0, CROP_SIZE, CROP_SIZE, 3), dtype=np.uint8)
    return np.stack([crop(rgb, p) for p in pixel_sets])


#: Side of the height map (`height_map`): the candidate's shape from its depth, in the crop's frame.
HEIGHT_SIZE = 16


def height_map(width: int, pixels: np.ndarray, local: np.ndarray, size: int = HEIGHT_SIZE) -> np.ndarray:
    """(size, size) float32: the candidate's height above the table in the frame of its `crop`, over its max.

    The RGB crop shows colour and outline but not shape: a red cube and a red ball seen from above are both a
    red blob. Its depth does: a ball's height map is a dome, a cube's a plateau with cliffs, a cup's a ring
    (rim) around a lower floor, a gear's a flat disk with a toothed edge. Pixel ``pixels[i]`` (flat, image
    `width`) is at height ``local[i, 2]`` (the candidate's table-frame points, row for row); pixels that are not
    the candidate's are 0 (the table) like the crop's black, the map is area-resized like the crop and divided
    by its maximum, so it carries the shape and `shape_features` the size."""
    rr, cc, side = _square_box(pixels, width)
    canvas = np.zeros((side, side), dtype=np.float32)
    canvas[rr, cc] = np.maximum(np.asarray(local, dtype=np.float32)[:, 2], 0.0)
    small = cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA)
    top = float(small.max())
    return small / top if top > 1e-6 else small


def height_maps(width: int, pixel_sets: Sequence[np.ndarray], local_points: Sequence[np.ndarray]) -> np.ndarray:
    """(N, 16, 16) float32 `height_map` of each candidate."""
    if not pixel_sets:
        return np.zeros((0, HEIGHT_SIZE, HEIGHT_SIZE), dtype=np.float32)
    return np.stack([height_map(width, p, q) for p, q in zip(pixel_sets, local_points, strict=True)])


@lru_cache(maxsize=1)
def _blas_controller():
    """One threadpoolctl controller (building it inspects every loaded library: done once).

    A batch of a few dozen crops is far too small for a multi-threaded BLAS: on a busy 2-core machine two
    OpenBLAS threads made one prediction 40× slower (200 ms against 5 ms single-threaded).
    """
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _flush_subnormals(a: np.ndarray) -> np.ndarray:
    """`a` with its subnormal floats set to 0.

    A weight whose data gradient stays far below Adam's epsilon (an input and a hidden unit that rarely matter
    together) sees only the L2 penalty, which then shrinks it geometrically, into the subnormal range after a
    few dozen epochs, where every multiplication takes the CPU's slow path: 2.6 % of the first layer of the
    height-map network (on inputs of every kind, in 111 of its 256 units) made it take 36 ms instead of 3 for
    222 rows. A subnormal weight's contribution is below the precision of any activation it is added to, so the
    output is the same (bit-identical on the 2,616 crops of the validation set)."""
    if not np.issubdtype(a.dtype, np.floating):
        return a
    tiny = np.finfo(a.dtype).tiny
    small = (a != 0) & (np.abs(a) < tiny)
    if not small.any():
        return a
    out = a.copy()
    out[small] = 0
    return out


class Network:
    """A fitted ``MLPClassifier``'s forward pass in numpy: the same operations in the same order as
    scikit-learn's ``_forward_pass_fast`` (ReLU hidden layers, softmax output), so the probabilities are
    bit-identical to ``MLPClassifier.predict_proba`` (tested), without importing scikit-learn."""

    def __init__(self, coefs: Sequence[np.ndarray], intercepts: Sequence[np.ndarray], classes: Sequence[str],
                 n_iter: int = 0) -> None:
        self.coefs_ = [_flush_subnormals(np.asarray(c)) for c in coefs]
        self.intercepts_ = [_flush_subnormals(np.asarray(b)) for b in intercepts]
        self.classes_ = np.asarray(classes)
        self.n_iter_ = int(n_iter)
        self.hidden_layer_sizes = tuple(int(c.shape[1]) for c in self.coefs_[:-1])

    @classmethod
    def from_sklearn(cls, mlp: Any) -> Network:
        if mlp.activation != "relu" or mlp.out_activation_ != "softmax":
            raise ValueError(f"only ReLU/softmax networks are supported, not {mlp.activation}/{mlp.out_activation_}")
        return cls(mlp.coefs_, mlp.intercepts_, [str(c) for c in mlp.classes_], mlp.n_iter_)

    def state(self) -> dict[str, Any]:
        return {"coefs": self.coefs_, "intercepts": self.intercepts_, "classes": [str(c) for c in self.classes_],
                "n_iter": self.n_iter_}

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        dtype = self.coefs_[0].dtype
        activation = np.asarray(x, dtype=dtype if x.dtype not in (np.float32, np.float64) else None)
        last = len(self.coefs_) - 1
        for i, (w, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            activation = activation @ w
            activation += b
            if i != last:
                np.maximum(activation, 0, out=activation)
        tmp = activation - activation.max(axis=1)[:, np.newaxis]
        np.exp(tmp, out=activation)
        activation /= activation.sum(axis=1)[:, np.newaxis]
        return activation


#: Bump when the network's input changes: a saved model of another version is stale (retrained on load).
#: 1: the crop; 2: and the size features; 3: and the height map.
FEATURES = 3
SHAPE_FEATURES = 3
#: Weight of the size features against the 3,072 pixel features at the input (so that the first layer's
#: initialisation does not drown them).
SHAPE_WEIGHT = 4.0


def _percentiles(columns: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """``np.percentile(columns, qs, axis=0)`` (its default linear interpolation, the same floats) from one
    `np.partition` instead of a sort per call: a tenth of the time on a few hundred points."""
    n = len(columns)
    pos = [q / 100 * (n - 1) for q in qs]
    below = [int(np.floor(p)) for p in pos]
    kth = sorted({k for b in below for k in (b, min(b + 1, n - 1))})
    part = np.partition(columns, kth, axis=0)
    out = np.empty((len(qs), *columns.shape[1:]), dtype=np.float64)
    for j, (p, b) in enumerate(zip(pos, below, strict=True)):
        a, c, t = part[b], part[min(b + 1, n - 1)], p - b
        diff = c - a
        out[j] = c - diff * (1 - t) if t >= 0.5 else a + diff * t  # numpy's `_lerp`
    return out


def shape_features(local_points: Sequence[np.ndarray]) -> np.ndarray:
    """(N, 3) float32: horizontal extents along the principal axes (major, minor) and height, in decimetres.

    `local_points` are each candidate's points in the table frame (z up from the table); the 2nd-98th
    percentiles make one flying pixel irrelevant."""
    out = np.zeros((len(local_points), SHAPE_FEATURES), dtype=np.float32)
    for i, pts in enumerate(local_points):
        pts = np.asarray(pts, dtype=np.float64)
        if len(pts) < 3:
            continue
        xy = pts[:, :2] - pts[:, :2].mean(axis=0)
        _, vecs = np.linalg.eigh(xy.T @ xy)
        columns = np.column_stack([xy @ vecs, pts[:, 2]])  # minor axis, major axis, height
        (lo_minor, lo_major, _), (hi_minor, hi_major, height) = _percentiles(columns, (2, 98))
        out[i] = ((hi_major - lo_major) * 10, (hi_minor - lo_minor) * 10, max(height, 0.0) * 10)
    return out


#: Weight of the height map's 256 values (each in [0, 1], like a pixel's) at the input.
HEIGHT_WEIGHT = 1.0


def features(crop_batch: np.ndarray, shapes: np.ndarray | None = None, heights: np.ndarray | None = None
             ) -> np.ndarray:
    """The network's input rows: the crop's pixels in [0, 1], then the height map's values (when given), then the
    size features (when given)."""
    x = crop_batch.reshape(len(crop_batch), -1).astype(np.float32) / 255.0
    parts = [x]
    if heights is not None:
        parts.append(HEIGHT_WEIGHT * np.asarray(heights, np.float32).reshape(len(crop_batch), -1))
    if shapes is not None:
        parts.append(SHAPE_WEIGHT * np.minimum(np.asarray(shapes, np.float32), 5.0))
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


class LabelClassifier:
    """The label detector: ``fit(crops, labels)`` learns, calling it labels candidates.

    Parameters
    ----------
    hidden_layer_sizes : the paper's 4 layers by default.
    random_state : seeds the network's initialisation and shuffling (training is deterministic per seed).
    max_iter : epochs of Adam.
    """

    def __init__(self, *, hidden_layer_sizes: tuple[int, ...] = (256, 128, 64, 32), random_state: int = 0,
                 max_iter: int = 200, alpha: float = 1e-4) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.random_state = random_state
        self.max_iter = max_iter
        self.alpha = alpha
        self.metadata: dict[str, Any] = {}

    def fit(self, crop_batch: np.ndarray, labels: Sequence[str], augment: bool = True,
            shapes: np.ndarray | None = None, heights: np.ndarray | None = None) -> LabelClassifier:
        """Learn from (N, 32, 32, 3) uint8 crops (and their (N, 3) `shape_features` and (N, 16, 16) `height_maps`,
        when given: the model then needs them to predict) and their labels (values of `CLASSES`)."""
        from sklearn.neural_network import MLPClassifier

        unknown = sorted(set(labels) - set(CLASSES))
        if unknown:
            raise BadInput(f"unknown label(s) {unknown}; labels are {', '.join(CLASSES)}")
        if len(crop_batch) != len(labels) or len(labels) == 0:
            raise BadInput("fit needs as many crops as labels, and at least one")
        x, y = np.asarray(crop_batch), np.asarray(labels)
        sh = None if shapes is None else np.asarray(shapes, np.float32)
        hm = None if heights is None else np.asarray(heights, np.float32)
        if augment:  # a mirrored object is the same object seen from the other side
            x, y = np.concatenate([x, x[:, :, ::-1]]), np.concatenate([y, y])
            sh = None if sh is None else np.concatenate([sh, sh])
            hm = None if hm is None else np.concatenate([hm, hm[:, :, ::-1]])
        self.uses_shape = sh is not None
        self.uses_height = hm is not None
        started = time.perf_counter()
        mlp = MLPClassifier(hidden_layer_sizes=self.hidden_layer_sizes, random_state=self.random_state,
                            max_iter=self.max_iter, alpha=self.alpha, early_stopping=len(y) >= 50,
                            n_iter_no_change=15)
        mlp.fit(features(x, sh, hm), y)
        self.model_ = Network.from_sklearn(mlp)
        self.classes_ = tuple(str(c) for c in self.model_.classes_)
        self.metadata = {**self.metadata, "train_crops": int(len(labels)), "fit_s": time.perf_counter() - started,
                         "classes": list(self.classes_), "label_space": list(CLASSES),
                         "random_state": self.random_state,
                         "features": FEATURES if hm is not None else 2 if sh is not None else 1,
                         "hidden_layer_sizes": list(self.hidden_layer_sizes), "epochs": int(self.model_.n_iter_)}
        return self

    uses_shape = False
    uses_height = False

    def predict_proba(self, crop_batch: np.ndarray, shapes: np.ndarray | None = None,
                      heights: np.ndarray | None = None) -> np.ndarray:
        """(N, len(CLASSES)) probabilities in the order of `CLASSES` (classes unseen in training get 0).

        `shapes` (the candidates' `shape_features`) and `heights` (their `height_maps`) are needed by a model
        fitted with them, ignored otherwise."""
        if not hasattr(self, "model_"):
            raise RuntimeError("LabelClassifier is not fitted")
        if self.uses_shape and shapes is None:
            raise ValueError("this label model needs the candidates' shape_features")
        if self.uses_height and heights is None:
            raise ValueError("this label model needs the candidates' height_maps")
        out = np.zeros((len(crop_batch), len(CLASSES)))
        if len(crop_batch):
            x = np.asarray(crop_batch)
            n = len(x)
            sh = hm = None
            if self.uses_shape:
                sh = np.asarray(shapes, np.float32)
                sh = np.concatenate([sh, sh])
            if self.uses_height:
                hm = np.asarray(heights, np.float32)
                hm = np.concatenate([hm, hm[:, :, ::-1]])
            # test-time mirroring: the network was trained on crops and their mirror images (`fit`), so a crop
            # and its mirror are two views of one object; their mean probability, from one batch of 2N, is
            # the label (on the 30 benchmark scenes it fixes a ball that one view calls a cube)
            with _blas_controller().limit(limits=1, user_api="blas"):
                both = self.model_.predict_proba(features(np.concatenate([x, x[:, :, ::-1]]), sh, hm))
            proba = (both[:n] + both[n:]) / 2
            for j, c in enumerate(self.classes_):
                out[:, CLASSES.index(c)] = proba[:, j]
        return out

    def __call__(self, rgb: np.ndarray, pixel_sets: Sequence[np.ndarray], space: str = "full",
                 local_points: Sequence[np.ndarray] | None = None) -> list[dict]:
        """One ``{"label": str, "label_scores": {class: p}}`` per candidate, in one batch (classes of `space`).

        `local_points`: each candidate's points in the table frame, row for row its pixels' (for the size
        features and the height map)."""
        shapes = shape_features(local_points) if self.uses_shape and local_points is not None else None
        heights = (height_maps(rgb.shape[1], pixel_sets, local_points)
                   if self.uses_height and local_points is not None else None)
        proba = self.predict_proba(crops(rgb, pixel_sets), shapes, heights)
        classes = CLASSES
        if space != "full":
            kept = [*labels(space), OTHER_LABEL]
            idx = [CLASSES.index(c) for c in kept]
            other = proba.sum(axis=1) - proba[:, idx[:-1]].sum(axis=1)
            proba = np.concatenate([proba[:, idx[:-1]], other[:, None]], axis=1)
            classes = tuple(kept)
        return [{"label": classes[int(np.argmax(row))],
                 "label_scores": {c: round(float(v), 4) for c, v in zip(classes, row, strict=True)}}
                for row in proba]

    def save(self, path: Path) -> Path:
        """Write the network's arrays and metadata (`lpmtool.model_files`: npz + JSON, no pickle)."""
        from lpmtool import model_files

        return model_files.save(path, "label", {
            "network": self.model_.state(), "classes": list(self.classes_), "metadata": self.metadata,
            "uses_shape": self.uses_shape, "uses_height": self.uses_height,
            "params": {"hidden_layer_sizes": self.hidden_layer_sizes, "random_state": self.random_state,
                       "max_iter": self.max_iter, "alpha": self.alpha}}, features=self.metadata.get("features"))

    @classmethod
    def load(cls, path: Path) -> LabelClassifier:
        from lpmtool import model_files

        hint = "retrain with `lpmtool perception train`"
        blob, _ = model_files.load(path, "label", hint=hint)
        try:
            params = blob["params"]
            obj = cls(**{k: tuple(v) if k == "hidden_layer_sizes" else v for k, v in params.items()})
            net = blob["network"]
            obj.model_ = Network(net["coefs"], net["intercepts"], net["classes"], net.get("n_iter", 0))
            obj.classes_, obj.metadata = tuple(blob["classes"]), dict(blob["metadata"])
            obj.uses_shape = bool(blob.get("uses_shape", False))
            obj.uses_height = bool(blob.get("uses_height", False))
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            raise BadInput(f"{model_files.display(Path(path))}: not a label model ({type(exc).__name__}: "
                           f"{str(exc)[:60]}); {hint}") from None
        if not set(ALL_LABELS) <= set(obj.metadata.get("label_space", ())):
            raise StaleLabelModel(f"{path}: a label model trained before the object kinds (cup, gear, cube, ball) "
                                  "were labels; retrain with `lpmtool perception train`")
        return obj


class StaleLabelModel(BadInput):
    """A saved label model trained before the current classes (the object kinds)."""


class MissingLabelModel(BadInput):
    """No saved label model where one was expected."""


def default_model_path() -> Path:
    return paths.models_dir() / MODEL_FILE


def load_label_model(path: Path | None = None) -> LabelClassifier:
    """The saved label model (default `default_model_path()`). Perception only loads it: training renders
    scenes in the simulator, which is `lpmtool.evaluation.label_training`'s work (``lpmtool perception train``;
    its ``load_or_train`` trains a missing model first), never perception's. The default, in the checkout's
    own ``models/``, is the shipped network on first use (`lpmtool.shipped.seed`, saying so), as for the LPM."""
    if path is None and not os.environ.get("LPMTOOL_MODELS"):
        from lpmtool import shipped

        shipped.seed(paths.models_dir())
    path = Path(path) if path is not None else default_model_path()
    if not path.exists():
        raise MissingLabelModel(f"no label model at {path}; train it with `lpmtool perception train`")
    return LabelClassifier.load(path)
