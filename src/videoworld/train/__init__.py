"""Training: one loop (``trainer.fit``) for every model, tasks, recipes and checkpoints."""
