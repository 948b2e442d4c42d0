"""Evaluation of perception against the simulator's ground truth (the only perception code that reads it).

`matching` pairs world-model candidates with true objects by pixel overlap and scores the segmentation;
`perception` scores every element family over scenes; `label_training` builds the label MLP's training set from
rendered scenes (ground truth gives the labels of the pipeline's own candidates).
"""
