"""Counterexample-guided robust tuning (`dpctl tune`): the parameters that hold the criteria
against the worst cases the falsifier finds. `models` (files), `space` (the unit cube of the
parameters), `loop` (tune, falsify, add, repeat), `command` (outputs), `plots`."""
