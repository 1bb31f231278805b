"""wholebody."""
