"""The solver room: configuration, the local stage, the receding-horizon loop, batching."""
