"""What every layer shares: the one user-facing error type, atomic file writes, reading a
YAML settings file, the CSV frames the stages hand to each other, and the frame of a
pipeline job (its output and errors to the rule's log).

Imports nothing from the rest of the package."""
