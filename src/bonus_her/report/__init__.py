"""What a reader sees: the figures (registered in `figure_specs`, drawn in `figures`), the
LaTeX tables, the analysis stage's tables, and the reproducible PDF build.

May import every layer but `training` and the command line."""
