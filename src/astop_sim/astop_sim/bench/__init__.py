"""Benchmarks: ``ros2 run astop_sim bench physics|world|trials|soak|bag``."""
