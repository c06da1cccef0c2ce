"""`python -m contour_gym` is the `contour-gym` command."""
import sys

from .cli import main

sys.exit(main())
