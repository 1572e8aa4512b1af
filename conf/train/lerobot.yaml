# Training of LeRobot's baselines (dexbev/policies/lerobot/training.py): lerobot-train's step with the policy's own
# optimiser and scheduler presets. What a CPU needs: a time budget of one core, resume states, and the
# schedule fitted to the budget after timing the first steps.
steps: 100000              # lerobot-train's default; the time budget ends the run first on a CPU
batch_size: 8              # lerobot-train's default
max_minutes: 60            # the equal budget on Lift: one hour of CPU time of one core (the suite's: lerobot_suite.yaml)
checkpoint_every: 200      # steps between resume states (<out>/resume.pt)
seed: 1000                 # lerobot-train's default
