"""Planning a study before it runs: synthetic studies drawn at chosen or measured spreads
(`simulate`), the calibration of a sequential design's levels and its operating
characteristics on them (`design_calibration`), and the seed-to-seed spread and cost
measured on real trainings that a design is sized from (`spread`).

Calls the analysis layer (the very tests a study runs); nothing the workflow runs imports
it, so the tables and claims of a run do not depend on it."""
