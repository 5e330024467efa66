"""`python -m dpctl`: the same as the `dpctl` command."""

from dpctl.console import entry

entry()
