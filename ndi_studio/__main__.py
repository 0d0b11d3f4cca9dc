import sys

from .cli import main

if __name__ == "__main__":  # not when a worker process (ndi_studio.workers, spawn) imports it as __mp_main__
    sys.exit(main())
