"""Learned models: the DVQ-VAE-2 grasp sampler and its baselines (``graspkit.learn.grasp``), their training and sampling."""
