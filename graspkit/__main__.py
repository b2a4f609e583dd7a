"""``python -m graspkit`` runs the CLI."""

from graspkit.cli.main import run

if __name__ == "__main__":
    run()
