"""contour-gym: the Ghaffari-Ulsoy two-axis contouring stage as a Gymnasium environment."""
__version__ = "0.1.0"
