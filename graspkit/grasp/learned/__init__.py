"""The learned grasp sampler: models, the sampling pipeline, refinement, ranking, retrieval, data and training."""
