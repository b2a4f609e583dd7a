"""Hand-induced deformation of soft objects: contact targets, the Deformation Graph and surface-ARAP baselines."""
