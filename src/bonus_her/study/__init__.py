"""The study: training cells (P, B, N), the tasks supported, every training setting with its
range (`config`), a study preset and its schema expanded into cells (`preset`), the results
tree of a pipeline run (`layout`) and which of its cells are finished (`status`).

May import `bonus_her.common` only. Nothing here imports torch or the simulator: the
workflow is parsed with these modules alone."""
