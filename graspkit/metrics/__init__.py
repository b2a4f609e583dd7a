"""The field's grasp metrics, protocol-exact, plus graspkit's stricter ones. See docs/metrics.md."""
