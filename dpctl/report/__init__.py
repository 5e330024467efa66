"""`dpctl report`: verdicts recomputed from MCAP logs, summaries, paper-style figures.

`recompute` (metrics and verdict from a log), `render` (terminal, Markdown, HTML, JSON) and
`build` (the command's driver) never import matplotlib; only `plots` does, and only when figures
are asked for.
"""
