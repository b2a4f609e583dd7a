"""``python -m graspkit`` runs the CLI."""

from graspkit.cli import entry

if __name__ == "__main__":
    entry()
