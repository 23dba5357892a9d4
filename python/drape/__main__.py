import sys

from .cli import main

if __name__ == "__main__":  # Dask's local workers start by importing the main module again
    sys.exit(main())
