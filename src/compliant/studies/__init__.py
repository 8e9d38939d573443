"""Studies: many runs of one scenario, a sweep of configuration keys or a tuning of its gains.

`grid` parses and validates a sweep's `--grid` keys, `jobs` runs one scenario on one seed in a
worker and returns its metrics as one flat row, `pool` hands jobs to a local pool of processes or
to a Ray cluster (the same jobs, the same rows), `sweep` and `tune` are the two commands, `space`
is the tuning's search space and constraints, `evaluate` its report on unseen seeds, `tables`, `figures` and
`progress` write what they found.
"""
