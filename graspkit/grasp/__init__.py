"""Grasps of rigid objects: the closing, synthesis (``grasp.synth``) and the learned sampler (``grasp.learned``)."""
