"""The commands of `dpctl`, one module each (`dpctl.cli.COMMANDS` says which is where).

A command's module is imported only when that command runs; it imports what it uses at its
top. `dpctl.commands.output` holds what every command prints with.
"""
