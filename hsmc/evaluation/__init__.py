"""Scoring the learner against the ground truth: metrics (one ARI), the truth labelling
of the continuous world, the paper's batch method as the baseline, and ``hsmc eval``."""
