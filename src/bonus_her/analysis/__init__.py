"""From result files to numbers: a training seed's files checked and condensed into a run
record (`results`), the aggregate tables, the statistics with the training seed as the unit
of replication, the paper's claims as hypothesis tests, the comparison with the paper's
table, the check of the bonus rule, the sequential looks, and the learning benchmark.
Planning a study (synthetic studies, calibration, measured spread) is the `planning` layer
above it.

May import `common`, `study` and `files`; never training code, so the analysis of a run
needs no simulator."""
