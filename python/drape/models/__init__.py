"""PyTorch reference models (the trainers build on them; the core is checked against them)."""
