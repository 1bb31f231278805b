"""object_layer."""
