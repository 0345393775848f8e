"""Ctrl-C ends a command with exit 130 even when its KeyboardInterrupt never reached the CLI."""

import os
import signal
import sys

import click
from click.testing import CliRunner
from suture.cli.app import common


@click.command()
@common
@click.option("--swallow", is_flag=True)
def interrupted_command(swallow: bool) -> None:
    try:
        os.kill(os.getpid(), signal.SIGINT)
    except KeyboardInterrupt:
        if not swallow:
            raise
    # what a build whose workers' children died of the same Ctrl-C reports: failed assets
    click.echo("2 assets failed", err=True)
    sys.exit(1)


def test_a_ctrl_c_whose_keyboardinterrupt_was_lost_still_exits_130():
    r = CliRunner().invoke(interrupted_command, ["--swallow"])
    assert (r.exit_code, r.stderr.splitlines()[-1]) == (130, "suture: interrupted")


def test_a_ctrl_c_that_reaches_the_cli_exits_130_once():
    r = CliRunner().invoke(interrupted_command, [])
    assert r.exit_code == 130
    assert r.stderr.splitlines() == ["suture: interrupted"]


def test_the_sigint_handler_is_put_back_after_the_command():
    before = signal.getsignal(signal.SIGINT)
    CliRunner().invoke(interrupted_command, ["--swallow"])
    assert signal.getsignal(signal.SIGINT) is before
