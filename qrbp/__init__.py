"""qrbp: the command line that ties flight/, bench/ and groundstation/ together.

This package sits above the three layers (flight <- bench <- groundstation) and may import
all of them; it holds only the CLI dispatcher and commands that compose layers (``qrbp sim``).
"""

__version__ = "0.1.0"
