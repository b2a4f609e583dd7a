"""Grasp synthesis: placement and closing (``close``), the energy optimiser and validation (``optimize``), the
training objects and the sharded dataset."""

#: How ``graspkit.grasp.synth.api.synthesize`` makes candidates (``SynthConfig.method``); here so the CLI can check it
#: without importing torch.
METHODS = ("close", "optimize")
