"""Closed-loop evaluation in the simulated benchmark: how action chunks are executed (``control``), how a
benchmark observation becomes the model's input (``adapter``, openpi's ``policies/`` role), and the
seeded episodes run in worker processes (``runner``, one ``EvalJob`` each)."""
