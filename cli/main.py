"""Entry point of the ``suture`` command."""

from __future__ import annotations

from suture.cli.app import cli


def main() -> None:
    cli(prog_name="suture")


if __name__ == "__main__":
    main()
