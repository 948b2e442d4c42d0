"""Perception: from one RGB-D observation to a world model, running a configuration of perceptual symbols.

Reads only the observation (RGB, depth, camera). Modules: `cloud` (back-projection), `segmentation` (RANSAC
table, clustering into candidates), one module per element family (`color`, `geometry`, `label`, `bbox`,
`region`, `pose`) and `pipeline` (executes a configuration).
"""

from lpmtool.perception.cloud import PointCloud, back_project
from lpmtool.perception.label import LabelClassifier
from lpmtool.perception.pipeline import Pipeline
from lpmtool.perception.segmentation import Candidate, Segmentation, TablePlane, segment

__all__ = ["Candidate", "LabelClassifier", "Pipeline", "PointCloud", "Segmentation", "TablePlane",
           "back_project", "segment"]
