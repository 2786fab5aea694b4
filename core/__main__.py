"""``python -m tooluse.core`` runs the command line."""

from .cli import main

if __name__ == "__main__":  # not again in a worker process (spawn imports this module as __mp_main__)
    main()
