"""Multi-agent RL: vector adapter, MAPPO policy, training, callbacks."""
