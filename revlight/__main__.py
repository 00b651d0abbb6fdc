"""``python -m revlight``: see revlight.app."""

from revlight.app import main

if __name__ == "__main__":
    main()
