"""The PettingZoo environment: config, observations, reward, rendering."""
