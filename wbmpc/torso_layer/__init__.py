"""torso_layer."""
