"""The bottom layer: plain data shared by every core."""
