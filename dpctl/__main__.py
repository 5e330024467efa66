"""`python -m dpctl`: the same as the `dpctl` command."""

from dpctl.cli import entry

entry()
