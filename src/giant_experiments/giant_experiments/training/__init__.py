"""PPO training of the GIANT policy on many simulated worlds at once (``giant_train``)."""
