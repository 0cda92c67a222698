"""Code generation: the model factory's functions as C, written to ``generated/``."""
