"""The commands of `dpctl`, one module each, imported when it runs (`dpctl.cli.COMMANDS`)."""
